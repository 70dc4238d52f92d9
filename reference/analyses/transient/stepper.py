"""One time step of the transient analysis: the step's (non)linear problem and the stepper that owns the state.

The unknown of a step is u_{n+1}. Starting from the predictor u* = u_n + Δt v_n + ½Δt² a_n, with
the driven DOFs at g(t_{n+1}), each (Newton) correction solves J δ = −R(u), Cᵀδ = 0, δ = 0 on
Dirichlet DOFs, J = c_M M + c_C C + c_K K_T(u) (the package docstring; docs/transient.md).
"""
from __future__ import annotations

from petsc4py import PETSc

from core.errors import ConvergenceError
from reference.algebra.constrained import ConstrainedSystem
from reference.algebra.newton import NewtonFailure, NewtonSolver, format_history
from reference.analyses.transient.initial import initial_state
from reference.analyses.transient.options import Settings, scheme_words, stability_fix
from reference.analyses.transient.system import TransientSystem


class StepProblem:
    """R(u_{n+1}) of one generalised-α step and its (modified) Newton correction (newton.py protocol)."""

    def __init__(self, sys: TransientSystem, s: Settings):
        self.sys, self.s = sys, s
        sc = s.scheme
        self.cm, self.cc, self.ck = sc.jacobian_coefficients(s.dt)
        ar, br = sys.alpha_r, sys.beta_r
        # J = (c_M + c_C α) M + c_C β K + c_K K_T: the part without K_T is constant.
        self.jm, self.jk = self.cm + self.cc * ar, self.cc * br
        self.factorizations = 0
        self.j_inf = 0.0
        self.system: ConstrainedSystem | None = None
        self.J: PETSc.Mat | None = None
        self.full = s.newton == "full"
        self._last_norm = None
        self._fixed_part = None
        if s.nonlinear:
            self._fixed_part = sys.combination(self.jm, self.jk, 0.0) if (self.jm or self.jk) else None
        v = sys.new_vec
        self.a_new, self.v_new, self.mix, self.tmp = v(), v(), v(), v()
        self.fext_new = v()
        self.fint_new = v()
        self.state = None   # (t_new, u_n, v_n, a_n, fint_n, fext_n)

    # -------------------------------------------------------- factorisation
    def factorize(self, u: PETSc.Vec | None) -> None:
        """Factorise J at u (linear: once, u ignored)."""
        if self.system is not None:
            self.system.destroy()
            self.J.destroy()
        sys = self.sys
        if self.s.nonlinear:
            J = sys.op.tangent(u)                       # Dirichlet rows/columns: identity
            J.scale(self.ck)
            if self._fixed_part is not None:
                J.axpy(1.0, self._fixed_part, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
            J.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        else:
            J = sys.combination(self.jm, self.jk + self.ck, 1.0)
        self.J = J
        self.j_inf = J.norm(PETSc.NormType.INFINITY)
        self.system = ConstrainedSystem(J, sys.C, prefix="nomo_transient_")
        self.factorizations += 1

    # -------------------------------------------------------- the step
    def begin(self, t_new: float, u_n, v_n, a_n, fint_n, fext_n) -> None:
        """Start a step: its end time t_{n+1} (s) and the state at t_n that the residual uses."""
        self.state = (t_new, u_n, v_n, a_n, fint_n, fext_n)
        self._last_norm = None

    def residual(self, u: PETSc.Vec, r: PETSc.Vec) -> None:
        """R(u) with Dirichlet rows and constraint reactions removed (N).

        Leaves a_{n+1}, v_{n+1}, f_ext(t_{n+1}) (and f_int(u) when nonlinear) of this u in
        ``a_new``, ``v_new``, ``fext_new``, ``fint_new``. Matrix products are merged (the
        damping C = αM + βK folds into the M and K products): two per call.
        """
        sys, sc, dt = self.sys, self.s.scheme, self.s.dt
        t_new, u_n, v_n, a_n, fint_n, fext_n = self.state
        am, af = sc.alpha_m, sc.alpha_f
        ar, br = sys.alpha_r, sys.beta_r
        sc.acceleration(u, u_n, v_n, a_n, dt, out=self.a_new)
        sc.velocity(v_n, a_n, self.a_new, dt, out=self.v_new)
        # M [(1−α_m) a_{n+1} + α_m a_n + α ((1−α_f) v_{n+1} + α_f v_n)]
        self.mix.zeroEntries()
        self.mix.maxpy([1.0 - am, am, ar * (1.0 - af), ar * af], [self.a_new, a_n, self.v_new, v_n])
        sys.M.mult(self.mix, r)
        # K [β ((1−α_f) v_{n+1} + α_f v_n)] (+ (1−α_f) u + α_f u_n when f_int = K u)
        self.mix.zeroEntries()
        if self.s.nonlinear:
            if br:
                self.mix.maxpy([br * (1.0 - af), br * af], [self.v_new, v_n])
                sys.K.mult(self.mix, self.tmp)
                r.axpy(1.0, self.tmp)
            sys.internal_force(u, self.fint_new)
            r.maxpy([1.0 - af, af], [self.fint_new, fint_n])
        else:
            self.mix.maxpy([br * (1.0 - af), br * af, 1.0 - af, af], [self.v_new, v_n, u, u_n])
            sys.K.mult(self.mix, self.tmp)
            r.axpy(1.0, self.tmp)
        sys.external_force(t_new, u, self.fext_new)
        r.maxpy([-(1.0 - af), -af], [self.fext_new, fext_n])
        sys.zero_fixed(r)
        sys.remove_reactions(r)

    def residual_floor(self, u: PETSc.Vec) -> float:
        """Round-off level of ‖R(u)‖ (N), below which Newton cannot go (reference.algebra.newton)."""
        return self.sys.residual_floor(u, self.j_inf)

    def solve_linearised(self, u: PETSc.Vec, r: PETSc.Vec) -> PETSc.Vec:
        """δ with J δ = −r, Cᵀδ = 0; J refactorised as the Newton policy says (linear: never)."""
        norm = r.norm()
        first = self._last_norm is None
        slow = not first and norm > self.s.refactor_ratio * self._last_norm
        if self.s.nonlinear and (self.system is None or self.full or slow
                                 or (first and self.s.newton == "modified")):
            self.factorize(u)
        self._last_norm = norm
        rhs = r.copy()
        rhs.scale(-1.0)
        du, _ = self.system.solve(rhs)
        rhs.destroy()
        return du

    def destroy(self):
        """Free the factorisation, J and the constant part of the Jacobian."""
        if self.system is not None:
            self.system.destroy()
            self.J.destroy()
        if self._fixed_part is not None:
            self._fixed_part.destroy()


class Stepper:
    """The scheme's state at t_n (u, v, a, f_int, f_ext) and the step to t_{n+1}: predictor, (Newton) solve, update.

    Built at t = 0 from :func:`initial_state` (u0, v0 in m, m/s or None, as :func:`integrate`
    takes them). :meth:`advance` solves step n → n + 1 and leaves u_{n+1} in ``u_new`` and
    its v, a, f_ext (f_int) in the step problem's ``*_new`` vectors, the state at t_n still in
    place (a recorder reads both); :meth:`accept` then makes t_{n+1} the current state.
    """

    def __init__(self, sys: TransientSystem, s: Settings, u0: PETSc.Vec | None = None,
                 v0: PETSc.Vec | None = None, say=None):
        self.sys, self.s = sys, s
        self.problem = StepProblem(sys, s)
        (self.u, self.v, self.a, self.fint, self.fext,
         self.initial_factorizations, self.initial_iterations) = initial_state(sys, s, u0, v0,
                                                                             say or (lambda msg: None))
        if not s.nonlinear:
            self.problem.factorize(None)
        self.newton = None
        if s.nonlinear:
            self.newton = NewtonSolver(rtol=s.rtol, atol=s.atol, max_iterations=s.max_iterations)
        self.times = s.times
        self.u_new: PETSc.Vec | None = None
        self._r = sys.new_vec()

    @property
    def factorizations(self) -> int:
        """Factorisations of the step matrix J so far (the initial state's not counted)."""
        return self.problem.factorizations

    @property
    def v_new(self) -> PETSc.Vec:
        """v_{n+1} (m/s) of the step just solved."""
        return self.problem.v_new

    @property
    def fext_new(self) -> PETSc.Vec:
        """f_ext(t_{n+1}, u_{n+1}) (N) of the step just solved."""
        return self.problem.fext_new

    def advance(self, n: int) -> int:
        """Solve step n → n + 1 into ``u_new``; the Newton iterations it took (1 when linear).

        Linear: one exact correction from the predictor. Nonlinear: Newton from the better of
        two predictors; a failure with a kept (stale) tangent is retried once with full
        Newton; a second failure raises :class:`ConvergenceError` naming the step and the fix.
        """
        sys, s, step, sc, dt = self.sys, self.s, self.problem, self.s.scheme, self.s.dt
        u, v, a, fint, fext, r = self.u, self.v, self.a, self.fint, self.fext, self._r
        t_new = self.times[n + 1]
        u_new = sc.predictor(u, v, a, dt)
        sys.prescribe(t_new, u_new)
        step.begin(t_new, u, v, a, fint, fext)
        if not s.nonlinear:
            # Linear: R is affine in u, one exact correction from the predictor.
            step.residual(u_new, r)
            d = step.solve_linearised(u_new, r)
            u_new.axpy(1.0, d)
            d.destroy()
            sc.acceleration(u_new, u, v, a, dt, out=step.a_new)
            sc.velocity(v, a, step.a_new, dt, out=step.v_new)
            iterations = 1
        else:
            step.residual(u_new, r)
            # The constant-acceleration predictor is the better start for smooth motion, but a
            # suddenly applied load makes a_n a spike near the loaded patch that ½Δt² a_n blows
            # up (inverted elements); then u_n + Δt v_n is better. Start from the smaller residual.
            r_norm = r.norm()
            alt = u.copy()
            alt.axpy(dt, v)
            sys.prescribe(t_new, alt)
            step.residual(alt, r)
            if r.norm() < r_norm:
                u_new.destroy()
                u_new = alt
                r_norm = r.norm()
            else:
                alt.destroy()
            scale = max(r_norm, fext.norm(), fint.norm(), step.fext_new.norm())
            sys.M.mult(a, sys._work)
            scale = max(scale, sys._work.norm())
            start = u_new.copy()
            try:
                res = self.newton.solve(step, u_new, reference=scale)
            except NewtonFailure as exc:
                if step.full:
                    raise _step_failure(n, t_new, s, exc) from None
                # A stale tangent can fail where a fresh one converges: retry with full Newton.
                u_new.destroy()
                u_new = start.copy()
                step.full = True
                try:
                    res = self.newton.solve(step, u_new, reference=scale)
                except NewtonFailure as exc2:
                    raise _step_failure(n, t_new, s, exc2) from None
                finally:
                    step.full = s.newton == "full"
            start.destroy()
            step.residual(u_new, r)       # a, v, f_int, f_ext of the converged u_{n+1}
            iterations = res.iterations
        self.u_new = u_new
        return iterations

    def accept(self) -> None:
        """Make the step just solved the current state (t_{n+1} becomes t_n)."""
        step = self.problem
        self.u.destroy()
        self.u = self.u_new
        self.u_new = None
        step.a_new.copy(self.a)
        step.v_new.copy(self.v)
        if self.s.nonlinear:
            step.fint_new.copy(self.fint)
        step.fext_new.copy(self.fext)

    def destroy(self) -> None:
        """Free the PETSc objects of the state and the step problem."""
        self.problem.destroy()
        for vec in (self.u, self.v, self.a, self.fint, self.fext, self._r, self.u_new):
            if vec is not None:
                vec.destroy()


def _step_failure(n, t, s, exc):
    # A nonlinear step that fails after many good ones is most often the scheme's instability on a
    # rotating or stiffening body (recorder.py's oscillation watch), not a too-large load step: name it.
    return ConvergenceError(
        f"transient step {n + 1}/{s.n_steps} (t = {t:.6g} s) did not converge: {exc.reason}; residual history "
        f"{format_history(exc.history)}. Scheme: {scheme_words(s)}. If a step-to-step oscillation preceded it "
        f"(see the warnings), {stability_fix(s)}; otherwise try a smaller dt (--set analysis.dt={s.dt / 2:g}) "
        f"or more max_iterations (now {s.max_iterations})")
