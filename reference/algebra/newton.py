"""Newton's method on PETSc objects, with an optional backtracking line search.

The problem is any object with two methods (PETSc Vecs in one layout):

    residual(u, r)          write R(u) into r (N); fixed DOFs and constraint
                            reactions already removed, so ‖R‖ = 0 at a solution
    solve_linearised(u, r)  return du with J(u) du = −r (J = ∂R/∂u, or an
                            approximation of it: then the iteration is quasi-Newton)
    residual_floor(u)       optional: the round-off level of ‖R(u)‖ (N)

Converged when ‖R(u_k)‖₂ ≤ max(atol, rtol · reference, floor), where
``reference`` is a force scale the caller gives (the applied load's norm;
default: the initial residual) and ``floor`` the problem's round-off level.
The floor matters for stiff, slender bodies: R = f_int − f_ext is a sum of
element forces of size ‖K‖‖u‖ that cancel to the net load, so ‖R‖ cannot go
below about ε‖K‖‖u‖ (measured on the 1 m, 10 mm elastica: 2e-6 N against a
350 N load, 1.5e-8 relative, where rtol = 1e-9 could never be met). Failure — iteration limit, a non-finite or exploding
residual, a failed linear solve — raises :class:`NewtonFailure`, a
ConvergenceError that carries the residual history, so a load-stepping
caller can cut its step; a Newton solve never returns an unconverged state.

No dolfinx.nls: its NonlinearProblem changed in DOLFINx 0.10 (SNES-based,
required options prefix), and this loop is 60 lines on PETSc Vecs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from petsc4py import PETSc

from core.errors import ConvergenceError, InputError, NumericalError

__all__ = ["LINE_SEARCHES", "NewtonFailure", "NewtonResult", "NewtonSolver", "format_history"]

LINE_SEARCHES = ("none", "backtrack", "energy")


def format_history(history) -> str:
    """'3.1e2, 4.5e1, 2.0e-3': residual norms, compactly."""
    def one(x):
        if not math.isfinite(x):
            return str(x)
        mant, exp = f"{x:.1e}".split("e")
        return f"{mant}e{int(exp)}"
    return ", ".join(one(float(h)) for h in history)


class NewtonFailure(ConvergenceError):
    """Newton stopped without converging. ``history``: residual norms (N); ``reason``: why, in words."""

    def __init__(self, reason: str, history: list[float]):
        self.reason = reason
        self.history = list(history)
        super().__init__(f"Newton did not converge: {reason}; residual history {format_history(history)}")


@dataclass
class NewtonResult:
    """A converged Newton solve: ``iterations`` linear solves, residual norms before each and at the end (N)."""

    iterations: int
    residual_history: list[float] = field(default_factory=list)
    tolerance: float = 0.0
    backtracks: int = 0

    @property
    def residual(self) -> float:
        """The final residual norm ‖R‖ (N)."""
        return self.residual_history[-1]


@dataclass(frozen=True)
class NewtonSolver:
    """Newton settings; :meth:`solve` runs one nonlinear solve.

    rtol, atol:        residual tolerances (atol in N), converged when ‖R‖ ≤ max(atol, rtol·reference)
    max_iterations:    linear solves allowed
    line_search:       'none' (full steps); 'backtrack' (halve the step until ‖R‖ decreases);
                       'energy' (step length s where du·R(u + s du) has dropped to half its value at
                       s = 0: the line minimum of the potential for hyperelastic problems, Bonet & Wood's
                       quadratic interpolation)
    max_backtracks:    residual evaluations per iteration for the line search
    divergence:        stop when ‖R‖ > divergence · max(reference, ‖R₀‖)
    """

    rtol: float = 1e-9
    atol: float = 0.0
    max_iterations: int = 25
    line_search: str = "none"
    max_backtracks: int = 8
    divergence: float = 1e8

    def __post_init__(self):
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise InputError(f"Newton max_iterations = {self.max_iterations!r}: must be a whole number >= 1 (e.g. 25)")
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise InputError(f"Newton {name} = {value!r}: must be a finite number >= 0 (e.g. rtol = 1e-9)")
        if self.rtol == 0 and self.atol == 0:
            raise InputError("Newton rtol = 0 and atol = 0: no residual can meet that; give rtol (e.g. 1e-9) or atol (N)")
        if self.line_search not in LINE_SEARCHES:
            raise InputError(f"Newton line_search = {self.line_search!r}: must be one of {', '.join(LINE_SEARCHES)}")

    def solve(self, problem, u: PETSc.Vec, reference: float | None = None, monitor=None) -> NewtonResult:
        """Solve R(u) = 0 in place, starting from u. ``monitor(iteration, residual_norm)`` if given."""
        r = u.duplicate()
        problem.residual(u, r)
        norm = r.norm()
        history = [norm]
        ref = norm if reference is None else max(float(reference), 0.0)
        floor = getattr(problem, "residual_floor", None)
        limit = self.divergence * max(ref, norm)
        backtracks = 0
        if monitor:
            monitor(0, norm)
        try:
            for it in range(self.max_iterations + 1):
                if not math.isfinite(norm):
                    raise NewtonFailure(f"residual is not finite after {it} iteration(s)", history)
                tol = max(self.atol, self.rtol * ref, floor(u) if floor else 0.0)
                if norm <= tol:
                    return NewtonResult(it, history, tol, backtracks)
                if norm > limit:
                    raise NewtonFailure(f"residual grew past {self.divergence:.0e} times its scale "
                                        f"after {it} iteration(s) (diverging)", history)
                if it == self.max_iterations:
                    break
                try:
                    du = problem.solve_linearised(u, r)
                except NumericalError as exc:
                    raise NewtonFailure(f"linear solve failed at iteration {it + 1} ({exc})", history) from None
                norm, nb = self._update(problem, u, du, r, norm)
                du.destroy()
                backtracks += nb
                history.append(norm)
                if monitor:
                    monitor(it + 1, norm)
            raise NewtonFailure(f"{self.max_iterations} iterations reached (tolerance {tol:.1e})", history)
        finally:
            r.destroy()

    def _update(self, problem, u, du, r, norm0):
        """u += s du (s = 1, or halved by backtracking); r = R(u). Returns (‖r‖, halvings)."""
        g0 = du.dot(r) if self.line_search == "energy" else 0.0
        u.axpy(1.0, du)
        problem.residual(u, r)
        norm = r.norm()
        if self.line_search == "none":
            return norm, 0
        if self.line_search == "energy":
            return self._energy_search(problem, u, du, r, g0, norm)
        s, n = 1.0, 0
        # Armijo-like acceptance on ‖R‖: a Newton direction decreases ‖R‖ for small enough s.
        while not (math.isfinite(norm) and norm <= (1.0 - 1e-4 * s) * norm0) and n < self.max_backtracks:
            u.axpy(-0.5 * s, du)
            s *= 0.5
            n += 1
            problem.residual(u, r)
            norm = r.norm()
        return norm, n

    def _energy_search(self, problem, u, du, r, g0, norm):
        """Step length s with |du·R(u + s du)| ≤ ½|du·R(u)| (u holds u + du, r its residual on entry).

        g(s) = du·R(u + s du) is the slope of the potential along du; a Newton
        direction has g(0) < 0. Bonet & Wood (Nonlinear continuum mechanics,
        §7.5.1): fit g(s) ≈ (1 − s) g(0) + s² g(1) through the last trial and take its root.
        """
        if not (g0 < 0.0 and math.isfinite(norm)):
            return norm, 0            # not a descent direction of a potential: keep the full step
        s, n = 1.0, 0
        g = du.dot(r)
        while abs(g) > 0.5 * abs(g0) and n < self.max_backtracks:
            a = g0 / g
            s_new = s * (a / 2 + math.sqrt((a / 2) ** 2 - a) if a < 0 else a / 2)
            s_new = min(max(s_new, 0.1 * s), 1.0) if math.isfinite(s_new) else 0.5 * s
            if abs(s_new - s) < 1e-3:
                break
            u.axpy(s_new - s, du)
            s = s_new
            n += 1
            problem.residual(u, r)
            g = du.dot(r)
        return r.norm(), n
