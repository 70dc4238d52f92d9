"""Geometrically nonlinear static reference: St. Venant–Kirchhoff, load stepping, Newton.

Solves, for load factors λ up to ``load_factor``,

    R(u) = f_int(u) − λ [ f_dead + Σ_j rotate(R_j(u), b_j) ] + C μ = 0,   Cᵀu = 0,

f_int from :mod:`reference.hyperelastic`; f_dead = Σ B_j p_j of the dead
loads (time functions at t = 0), assembled once; b_j = B_j p_j of follower
loads, each node's vector turned by the finite rotation R_j of its patch
(:mod:`reference.finite_motion`); C the interface supports (linear Bᵀu
constraints, exact but linear: an approximation for a constrained patch
that turns a lot; clamps use Dirichlet). The residual that Newton measures
is R with the Dirichlet rows zeroed and the constraint reactions C μ
removed (its projection orthogonal to the columns of C).

Options ([analysis] table; defaults in OPTIONS): steps, max_iterations,
rtol, atol (N), max_step_cuts, line_search, load_factor, follower_tangent.
docs/nonlinear.md describes the formulation beside these names.
"""
from __future__ import annotations

import math

import numpy as np
from petsc4py import PETSc

from core.errors import ConvergenceError, InputError
from reference import dolfinx_compat as dfx
from reference.algebra.constrained import ConstrainedSystem
from reference.algebra.newton import LINE_SEARCHES, NewtonFailure, NewtonSolver, format_history
from reference.finite_motion import InterfaceFits, PatchFit, cross_nodal, rotate_nodal
from reference.hyperelastic import SVKOperator
from reference.model import ReferenceModel
from reference.results import AnalysisResult

OPTIONS = {
    "steps": 10,                  # equal load increments to load_factor
    "max_iterations": 25,         # Newton iterations per increment
    "rtol": 1e-9,                 # ‖R‖ ≤ max(atol, rtol ‖λ f_ref‖)
    "atol": 0.0,                  # N
    "max_step_cuts": 6,           # halvings of one increment before giving up
    "line_search": "none",        # or "backtrack"
    "load_factor": 1.0,           # final λ: the case's loads times this
    "follower_tangent": "consistent",  # or "neglect" (quasi-Newton)
    "predictor": "secant",        # or "none": first guess of an increment
}
FOLLOWER_TANGENTS = ("consistent", "neglect")
PREDICTORS = ("secant", "none")


def parse_options(raw: dict, source: str = "case") -> dict:
    """The analysis options with defaults, each checked; errors name the key, the value and the fix."""
    where = f"{source}: [analysis]"
    for key in raw:
        if key not in OPTIONS:
            raise InputError(f"{where} unknown option '{key}' for nonlinear_static (options: {', '.join(OPTIONS)})")
    opts = {**OPTIONS, **raw}

    def whole(key, lo):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise InputError(f"{where} {key} = {v!r}: must be a whole number >= {lo} (default {OPTIONS[key]})")

    def number(key, positive):
        v = opts[key]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and (v > 0 if positive else v >= 0)
        if not ok:
            raise InputError(f"{where} {key} = {v!r}: must be a finite number {'> 0' if positive else '>= 0'} "
                             f"(default {OPTIONS[key]})")
        opts[key] = float(v)

    whole("steps", 1)
    whole("max_iterations", 1)
    whole("max_step_cuts", 0)
    number("rtol", False)
    number("atol", False)
    v = opts["load_factor"]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v == 0:
        raise InputError(f"{where} load_factor = {v!r}: must be a finite, nonzero number (the final multiple of "
                         "the case's loads, default 1.0)")
    opts["load_factor"] = float(v)
    if opts["rtol"] == 0 and opts["atol"] == 0:
        raise InputError(f"{where} rtol = 0 and atol = 0: no residual meets that; give rtol (e.g. 1e-9) or atol (N)")
    if opts["line_search"] not in LINE_SEARCHES:
        raise InputError(f"{where} line_search = {opts['line_search']!r}: must be one of {', '.join(LINE_SEARCHES)}")
    if opts["follower_tangent"] not in FOLLOWER_TANGENTS:
        raise InputError(f"{where} follower_tangent = {opts['follower_tangent']!r}: must be 'consistent' (load "
                         "stiffness in the tangent, quadratic convergence) or 'neglect' (quasi-Newton)")
    if opts["predictor"] not in PREDICTORS:
        raise InputError(f"{where} predictor = {opts['predictor']!r}: must be 'secant' (extrapolate the last two "
                         "converged states) or 'none' (start from the last converged state)")
    return opts


class NonlinearStaticProblem:
    """R(u) and its Newton step at load factor ``lam`` for a reference model (the Newton protocol)."""

    def __init__(self, model: ReferenceModel, follower_tangent: str = "consistent"):
        self.model = model
        self.op = SVKOperator(model.eb, model.dirichlet)
        self.C = list(model.constraint_vecs)
        self.consistent = follower_tangent == "consistent"
        self.lam = 0.0
        self._k_inf = 0.0                        # ‖K_T‖∞ of the latest tangent, N/m
        self.f_dead = dfx.new_petsc_vec(model.eb.V)
        follower_by_iface: dict[str, PETSc.Vec] = {}
        for ld in model.case.loads:
            # Static: the loads as written; time functions are the transient history only
            # (as in model.load_vector() for the linear analyses).
            scale = 1.0
            vec = model.interfaces[ld.interface].load_vector(ld.vector6)
            if ld.follower:
                if ld.interface in follower_by_iface:
                    follower_by_iface[ld.interface].axpy(scale, vec)
                    vec.destroy()
                else:
                    vec.scale(scale)
                    follower_by_iface[ld.interface] = vec
            else:
                self.f_dead.axpy(scale, vec)
                vec.destroy()
        model.zero_dirichlet(self.f_dead)
        self.followers = []                      # (PatchFit, b_j)
        for name, b in follower_by_iface.items():
            model.zero_dirichlet(b)
            self.followers.append((PatchFit(model.eb, model.interfaces[name]), b))
        f_ref = self.f_dead.copy()
        for _, b in self.followers:
            f_ref.axpy(1.0, b)
        self.f_ref_norm = f_ref.norm()           # ‖f‖ at λ = 1 in the reference configuration, N
        f_ref.destroy()
        k = len(self.C)
        self._CtC_inv = np.linalg.inv(np.array([[ci.dot(cj) for cj in self.C] for ci in self.C])) if k else None
        self._work = self.f_dead.duplicate()
        self._fext = self.f_dead.duplicate()

    def external_force(self, u: PETSc.Vec, out: PETSc.Vec) -> PETSc.Vec:
        """λ [f_dead + Σ rotate(R_j(u), b_j)] (N)."""
        out.zeroEntries()
        out.axpy(self.lam, self.f_dead)
        for fit_obj, b in self.followers:
            rotate_nodal(b, fit_obj.fit(u).R, self._work)
            out.axpy(self.lam, self._work)
        return out

    def residual(self, u: PETSc.Vec, r: PETSc.Vec) -> None:
        """R(u) = f_int(u) − f_ext(u) (N) into r, Dirichlet rows zeroed and the constraint reactions removed."""
        self.op.internal_force(u, r)
        r.axpy(-1.0, self.external_force(u, self._fext))
        self.model.zero_dirichlet(r)
        if self.C:
            # Remove the constraint reactions: the part of R in span(C) is taken by the multipliers μ.
            mu = self._CtC_inv @ np.array([c.dot(r) for c in self.C])
            for mj, c in zip(mu, self.C):
                r.axpy(-mj, c)

    def residual_floor(self, u: PETSc.Vec) -> float:
        """Round-off level of ‖R(u)‖ (N): 4 ε ‖K_T‖∞ ‖u‖∞ with K_T from the latest tangent.

        R is a sum of element forces of size ‖K‖‖u‖ that cancel to the net
        load; ε‖K‖∞‖u‖∞ matched the floor Newton stalls at on the elastica
        (2e-6 N vs measured 0.5-2e-6 N at 10 and 20 elements); 4× is the margin.
        """
        return 4.0 * np.finfo(float).eps * self._k_inf * u.norm(PETSc.NormType.INFINITY)

    def solve_linearised(self, u: PETSc.Vec, r: PETSc.Vec) -> PETSc.Vec:
        """du with (K_T − λ ∂f_follower/∂u) du = −r, Cᵀdu = 0.

        K_T is symmetric and factorised (with the constraints, as in the linear
        analysis); the follower load stiffness is rank 3 per follower patch,
        λ U Wᵀ with U_k = node blocks R(e_k × b_i) and ω = Wᵀdu the patch's
        rotation increment, and enters by the Woodbury identity.
        """
        K = self.op.tangent(u)
        self._k_inf = K.norm(PETSc.NormType.INFINITY)
        system = ConstrainedSystem(K, self.C, prefix="nomo_nonlinear_")
        try:
            rhs = r.copy()
            rhs.scale(-1.0)
            du, _ = system.solve(rhs)
            rhs.destroy()
            if self.followers and self.consistent and self.lam != 0.0:
                ZU, W = [], []
                for fit_obj, b in self.followers:
                    fit = fit_obj.fit(u)
                    rows = fit_obj.rotation_rows(fit)
                    for k in range(3):
                        Uk = cross_nodal(b, np.eye(3)[k], fit.R)
                        Uk.scale(-self.lam)
                        self.model.zero_dirichlet(Uk)
                        ZU.append(system.solve(Uk)[0])
                        Uk.destroy()
                        W.append(rows[k])
                m = len(W)
                Msmall = np.eye(m) + np.array([[W[i].dot(ZU[j]) for j in range(m)] for i in range(m)])
                y = np.linalg.solve(Msmall, np.array([w.dot(du) for w in W]))
                for yj, zj in zip(y, ZU):
                    du.axpy(-float(yj), zj)
                for v in ZU + W:
                    v.destroy()
            return du
        finally:
            system.destroy()
            K.destroy()


def run(model: ReferenceModel, progress=None) -> AnalysisResult:
    """Geometrically nonlinear static solution of ``model``'s case: load steps to λ = load_factor.

    Newton in each step; a failed increment is halved (at most max_step_cuts halvings deep) and
    grows back after a success. ConvergenceError names the step and the fix. ``progress``: a callable.
    """
    opts = parse_options(model.case.options, model.case.source)
    say = progress or (lambda msg: None)
    problem = NonlinearStaticProblem(model, opts["follower_tangent"])
    newton = NewtonSolver(rtol=opts["rtol"], atol=opts["atol"], max_iterations=opts["max_iterations"],
                          line_search=opts["line_search"])
    n_steps, lam_end, max_cuts = opts["steps"], opts["load_factor"], opts["max_step_cuts"]
    say(f"nonlinear static (St. Venant-Kirchhoff): {model.n_dofs} DOFs, {n_steps} load steps to λ = {lam_end:g}, "
        f"{len(problem.followers)} follower patch(es), {len(problem.C)} interface constraints")

    motions = InterfaceFits(model.eb, model.interfaces)
    u = dfx.new_petsc_vec(model.eb.V)
    lam = 0.0
    u_prev, lam_prev = None, 0.0      # the converged state before u, for the secant predictor
    factors, iterations, finals, energies, cuts_per_step = [], [], [], [], []
    hist = {name: [] for name in model.interfaces}
    last_history: list[float] = []
    total_cuts = 0
    for k in range(1, n_steps + 1):
        start, target = lam, lam_end * k / n_steps
        level, cuts = 0, 0
        while lam != target:
            dlam = (target - start) / 2**level
            trial = target if abs(target - lam) <= abs(dlam) * (1 + 1e-12) else lam + dlam
            problem.lam = trial
            u_trial = u.copy()
            if u_prev is not None and opts["predictor"] == "secant":
                # Extrapolate along the path: from the second increment on this removes most of
                # the first Newton iteration's overshoot (membrane forces of a linear predictor).
                u_trial.axpy((trial - lam) / (lam - lam_prev), u)
                u_trial.axpy(-(trial - lam) / (lam - lam_prev), u_prev)
            try:
                res = newton.solve(problem, u_trial, reference=abs(trial) * problem.f_ref_norm)
            except NewtonFailure as exc:
                u_trial.destroy()
                level += 1
                cuts += 1
                if level > max_cuts:
                    note = f" after {cuts - 1} step cut(s), Δλ = {abs(dlam):.3g}" if cuts > 1 else ""
                    raise ConvergenceError(
                        f"nonlinear static did not converge at load step {k}/{n_steps} (λ = {trial:.6g}{note}): "
                        f"{exc.reason}; last converged load factor λ = {lam:.6g} of {lam_end:g} "
                        f"({len(factors)} converged step(s)); residual history {format_history(exc.history)}. "
                        f"Try more steps (--set analysis.steps={2 * n_steps}) or more step cuts "
                        f"(--set analysis.max_step_cuts={max_cuts + 4})") from None
                say(f"load step {k}/{n_steps}: Newton failed at λ = {trial:.4g} ({exc.reason}); "
                    f"cutting the increment to Δλ = {abs(dlam) / 2:.3g}")
                continue
            if u_prev is not None:
                u_prev.destroy()
            u_prev, lam_prev = u, lam
            u, lam = u_trial, trial
            factors.append(lam)
            iterations.append(res.iterations)
            finals.append(res.residual)
            energies.append(problem.op.energy(u))
            last_history = res.residual_history
            for name, m6 in motions(u).items():
                hist[name].append(m6)
            level = max(level - 1, 0)   # grow the increment back after a success
            sub = f" (sub-step λ = {lam:.4g})" if lam != target else ""
            say(f"load step {k}/{n_steps}{sub}: {res.iterations} Newton iterations, residual {res.residual:.1e}")
        cuts_per_step.append(cuts)
        total_cuts += cuts
    u.destroy()
    if u_prev is not None:
        u_prev.destroy()
    histories = {name: np.array(rows) for name, rows in hist.items()}
    summary = {
        "load_factor": lam,
        "steps": len(factors),
        "newton_iterations": iterations,
        "step_cuts": total_cuts,
        "final_residuals": finals,
        "residual_history": last_history,
        "strain_energy": energies[-1],
        "options": opts,
    }
    extra = {"newton_iterations": np.array(iterations), "final_residual": np.array(finals),
             "strain_energy": np.array(energies), "step_cuts": np.array(cuts_per_step)}
    return AnalysisResult("nonlinear_static", np.array(factors), "load_factor", histories, summary, extra)
