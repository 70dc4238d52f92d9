"""The initial state of the transient analysis: u0, v0 and the a0 that balances them at t = 0."""
from __future__ import annotations

from petsc4py import PETSc

from core.errors import ConvergenceError, InputError
from reference.algebra.constrained import ConstrainedSystem
from reference.analyses.transient.options import Settings
from reference.analyses.transient.system import TransientSystem


def initial_state(sys: TransientSystem, s: Settings, u0: PETSc.Vec | None, v0: PETSc.Vec | None, say):
    """(u, v, a, f_int, f_ext, factorisations, Newton iterations) at t = 0.

    u0, v0: given displacement (m) and velocity (m/s), or None: initial = "rest" (zero) or
    "static" (:func:`static_initial`). Held and driven DOFs are reset to their prescribed values.
    The acceleration solves M a0 = f(0) − C v0 − f_int(u0) (Cᵀa0 = 0, driven DOFs at the
    prescribed acceleration); the solve is skipped when that right-hand side is exactly zero or
    the state is a static start whose driven DOFs do not accelerate.
    """
    init_factorizations, init_iterations = 0, 0
    if u0 is not None:
        u = u0.copy()
    elif s.initial == "static":
        u, init_factorizations, init_iterations = static_initial(sys, s, say)
    else:
        u = sys.new_vec()
    v = v0.copy() if v0 is not None else sys.new_vec()
    a = sys.new_vec()
    for vec in (u, v):
        sys.zero_fixed(vec)
    sys.prescribe(0.0, u)
    sys.prescribed_rates(0.0, v, a)
    fint, fext = sys.new_vec(), sys.new_vec()
    sys.internal_force(u, fint)
    sys.external_force(0.0, u, fext)
    rhs = fext.copy()
    rhs.axpy(-1.0, fint)
    if sys.alpha_r or sys.beta_r:
        rhs.axpy(-1.0, sys.damping_force(v, sys._work, u))
    sys.M.mult(a, sys._work)               # the driven DOFs' acceleration acts on the free ones
    rhs.axpy(-1.0, sys._work)
    sys.zero_fixed(rhs)
    sys.remove_reactions(rhs)
    static_start = s.initial == "static" and u0 is None and v0 is None
    # A static start is in equilibrium (a0 = 0 up to round-off) unless driven DOFs accelerate at t = 0.
    if rhs.norm() > 0.0 and (not static_start or a.norm() > 0.0):
        Mb = sys.combination(1.0, 0.0, 1.0)
        cs = ConstrainedSystem(Mb, sys.C, prefix="nomo_transient_mass_")
        try:
            da, _ = cs.solve(rhs)
        finally:
            cs.destroy()
            Mb.destroy()
        a.axpy(1.0, da)
        da.destroy()
        init_factorizations += 1
    rhs.destroy()
    return u, v, a, fint, fext, init_factorizations, init_iterations


def static_initial(sys: TransientSystem, s: Settings, say) -> tuple[PETSc.Vec, int, int]:
    """u0 in equilibrium with the loads at t = 0 (driven DOFs at g(0) = 0): (u0, factorisations, Newton its)."""
    model = sys.model
    if not (sys.n_fixed or sys.C):
        raise InputError(f"{model.case.source}: [analysis] initial = \"static\" needs the body held ([[supports]] "
                         "or [[prescribed]]); a free body has no static solution. Use initial = \"rest\"")
    u = sys.new_vec()
    f = sys.new_vec()
    sys.external_force(0.0, u, f)
    if not s.nonlinear:
        Kb = sys.combination(0.0, 1.0, 1.0)
        cs = ConstrainedSystem(Kb, sys.C, prefix="nomo_transient_static_")
        try:
            u, _ = cs.solve(f)
        finally:
            cs.destroy()
            Kb.destroy()
        return u, 1, 0
    from reference.algebra.newton import NewtonFailure, NewtonSolver

    class _Static:
        lam = 1.0

        def residual(self, x, r):
            sys.internal_force(x, r)
            r.axpy(-self.lam, sys.external_force(0.0, x, sys._work))
            sys.zero_fixed(r)
            sys.remove_reactions(r)

        k_inf = 0.0

        def residual_floor(self, x):
            return sys.residual_floor(x, self.k_inf)

        def solve_linearised(self, x, r):
            K = sys.op.tangent(x)
            self.k_inf = K.norm(PETSc.NormType.INFINITY)
            cs = ConstrainedSystem(K, sys.C, prefix="nomo_transient_static_")
            self.factorizations += 1
            try:
                rhs = r.copy()
                rhs.scale(-1.0)
                return cs.solve(rhs)[0]
            finally:
                cs.destroy()
                K.destroy()

    prob = _Static()
    prob.factorizations = 0
    newton = NewtonSolver(rtol=s.rtol, atol=s.atol, max_iterations=s.max_iterations)
    its, n_inc = 0, 1
    for cut in range(7):
        x = sys.new_vec()
        try:
            for k in range(1, n_inc + 1):
                prob.lam = k / n_inc
                res = newton.solve(prob, x, reference=prob.lam * f.norm())
                its += res.iterations
            say(f"initial static state: {n_inc} load step(s), {its} Newton iterations")
            return x, prob.factorizations, its
        except NewtonFailure as exc:
            x.destroy()
            last = exc
            n_inc *= 2
    raise ConvergenceError(f"initial static state (initial = \"static\") did not converge in {n_inc // 2} load "
                           f"steps: {last.reason}")
