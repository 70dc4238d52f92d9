"""Transient nodal reference: M a + C v + f_int(u) = f(t, u), implicit, fixed step.

Linear (f_int = K u, one factorisation of the effective matrix for the
whole run) or geometrically nonlinear (St. Venant–Kirchhoff f_int from
:mod:`reference.hyperelastic`, (modified) Newton every step). Newmark β-γ or
generalised-α (:mod:`reference.algebra.time_schemes`). Rayleigh damping
C = α M + β K (K: the linear stiffness, also in the nonlinear analysis).
Supports: Dirichlet patches and exact interface constraints Cᵀu = 0 (the
effective matrix is symmetric positive definite, so
:class:`reference.algebra.constrained.ConstrainedSystem` enforces them every step);
prescribed rigid motion of interface patches as time-dependent Dirichlet
values (:mod:`reference.prescribed_motion`).

The unknown of a step is u_{n+1}. Starting from the predictor
u* = u_n + Δt v_n + ½Δt² a_n, with the driven DOFs set to their prescribed
values g(t_{n+1}), each (Newton) correction solves

    J δ = −R(u),   Cᵀδ = 0,   δ = 0 on Dirichlet DOFs,
    J = c_M M + c_C C + c_K K_T(u)

with R the generalised-α residual of time_schemes' docstring, its
Dirichlet rows removed (those DOFs are known) and its component in span(C)
removed (the constraint reactions take it). Matrices M and K are assembled
without boundary conditions, so R couples the free DOFs to the driven ones
correctly (the lifting of the prescribed values is in R itself).

Options ([analysis] table, type = "transient"; defaults in OPTIONS; the
formulation beside these names in docs/transient.md).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
from petsc4py import PETSc

from core.errors import ConvergenceError, InputError
from reference import dolfinx_compat as dfx
from reference.algebra.constrained import ConstrainedSystem
from reference.algebra.time_schemes import METHODS, Scheme
from reference.elasticity import assemble_mass, assemble_stiffness
from reference.model import ReferenceModel
from reference.prescribed_motion import PrescribedPatch, check_linear
from reference.results import AnalysisResult

OPTIONS = {
    "dt": None,                   # s, required
    "t_end": None,                # s, required (rounded up to a whole number of steps)
    "method": "newmark",          # or "generalized-alpha"
    "gamma": 0.5,                 # Newmark γ (average acceleration)
    "beta": 0.25,                 # Newmark β
    "rho_inf": 0.8,               # generalised-α spectral radius at ωΔt → ∞
    "rayleigh": None,             # [alpha (1/s), beta (s)]: C = alpha M + beta K
    "damping_ratio": None,        # ζ at both damping_frequencies: the Rayleigh pair that gives it
    "damping_frequencies": None,  # [f1, f2] Hz
    "initial": "rest",            # or "static": u0 = static solution for the loads at t = 0
    "nonlinear": False,           # true: St. Venant–Kirchhoff internal force, Newton every step
    "newton": "modified",         # tangent factorised at each step's first iteration, kept within the step;
                                  # "keep": kept across steps too; "full": refactorised every iteration
    "refactor_ratio": 0.1,        # modified/keep: refactorise when ‖R_k‖ > ratio · ‖R_{k-1}‖
    "max_iterations": 20,         # Newton iterations per step
    "rtol": 1e-8,                 # ‖R‖ ≤ max(atol, rtol · force scale of the step)
    "atol": 0.0,                  # N
    "field_every": None,          # write u, v to XDMF every N steps (from step 0)
    "field_times": None,          # or at the steps nearest these times (s)
    "field_file": None,           # XDMF path (default: <output>_fields.xdmf next to the result file)
}
INITIAL = ("rest", "static")
NEWTON = ("modified", "keep", "full")


# ---------------------------------------------------------------- options
@dataclass(frozen=True)
class Settings:
    """Validated transient options. Times in s; rayleigh = (alpha 1/s, beta s)."""

    scheme: Scheme
    dt: float
    n_steps: int
    rayleigh: tuple[float, float] = (0.0, 0.0)
    initial: str = "rest"
    nonlinear: bool = False
    newton: str = "modified"
    refactor_ratio: float = 0.1
    max_iterations: int = 20
    rtol: float = 1e-8
    atol: float = 0.0
    field_steps: tuple[int, ...] = ()
    field_file: str | None = None
    options: dict = field(default_factory=dict, repr=False)

    @property
    def t_end(self) -> float:
        return self.n_steps * self.dt

    @property
    def times(self) -> np.ndarray:
        return self.dt * np.arange(self.n_steps + 1)


def _number(where, key, value, lo=None, strict=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if strict else value >= lo
    if not ok:
        bound = "" if lo is None else f" {'>' if strict else '>='} {lo:g}"
        raise InputError(f"{where} {key} = {value!r}: must be a finite number{bound}")
    return float(value)


def parse_options(raw: dict, source: str = "case") -> Settings:
    """Settings from the [analysis] options; errors name the key, the value and the fix."""
    where = f"{source}: [analysis]"
    for key in raw:
        if isinstance(raw[key], dict):
            raise InputError(f"{where} '{key}' is a table ([analysis.{key}]): transient options go directly in "
                             f"[analysis], e.g. [analysis] type = \"transient\", dt = 1e-3, t_end = 1.0 "
                             f"(--set analysis.dt=...)")
        if key not in OPTIONS:
            raise InputError(f"{where} unknown option '{key}' for transient (options: {', '.join(OPTIONS)})")
    o = {**OPTIONS, **raw}
    for key in ("dt", "t_end"):
        if o[key] is None:
            raise InputError(f"{where} {key} is required for a transient analysis (s), e.g. dt = 1e-3, t_end = 1.0")
    dt = _number(where, "dt", o["dt"], 0.0, strict=True)
    t_end = _number(where, "t_end", o["t_end"], 0.0, strict=True)
    if t_end < dt:
        raise InputError(f"{where} t_end = {t_end!r} s is shorter than one step dt = {dt!r} s; "
                         "give t_end >= dt")
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    if n_steps > 10_000_000:
        raise InputError(f"{where} t_end / dt = {t_end / dt:.3g} steps: more than 1e7; give a larger dt")

    method = o["method"]
    if method not in METHODS:
        raise InputError(f"{where} method = {method!r} is unknown (methods: {', '.join(METHODS)})")
    if method == "newmark":
        if "rho_inf" in raw:
            raise InputError(f"{where} rho_inf is an option of method = \"generalized-alpha\"; "
                             "with Newmark give gamma and beta (or remove rho_inf)")
        try:
            scheme = Scheme.newmark(o["gamma"], o["beta"])
        except InputError as exc:
            raise InputError(f"{where} {exc}") from None
    else:
        for key in ("gamma", "beta"):
            if key in raw:
                raise InputError(f"{where} {key} is an option of method = \"newmark\"; generalised-α derives "
                                 "gamma and beta from rho_inf")
        try:
            scheme = Scheme.generalized_alpha(o["rho_inf"])
        except InputError as exc:
            raise InputError(f"{where} {exc}") from None

    rayleigh = (0.0, 0.0)
    if o["rayleigh"] is not None:
        if o["damping_ratio"] is not None or o["damping_frequencies"] is not None:
            raise InputError(f"{where}: give either rayleigh = [alpha, beta] or damping_ratio with "
                             "damping_frequencies, not both")
        r = o["rayleigh"]
        if not (isinstance(r, list) and len(r) == 2):
            raise InputError(f"{where} rayleigh = {r!r}: give [alpha, beta] (C = alpha M + beta K; alpha in 1/s, "
                             "beta in s), e.g. [0.5, 1e-5]")
        rayleigh = (_number(where, "rayleigh[0] (alpha)", r[0], 0.0), _number(where, "rayleigh[1] (beta)", r[1], 0.0))
    elif o["damping_ratio"] is not None or o["damping_frequencies"] is not None:
        zeta = o["damping_ratio"]
        freqs = o["damping_frequencies"]
        if zeta is None or freqs is None:
            raise InputError(f"{where}: damping_ratio and damping_frequencies go together, e.g. damping_ratio = 0.02, "
                             "damping_frequencies = [5.0, 50.0] (Hz)")
        zeta = _number(where, "damping_ratio", zeta, 0.0)
        if not (isinstance(freqs, list) and len(freqs) == 2):
            raise InputError(f"{where} damping_frequencies = {freqs!r}: give two frequencies [f1, f2] in Hz")
        f1 = _number(where, "damping_frequencies[0]", freqs[0], 0.0, strict=True)
        f2 = _number(where, "damping_frequencies[1]", freqs[1], 0.0, strict=True)
        if f1 == f2:
            raise InputError(f"{where} damping_frequencies = {freqs!r}: the two frequencies must differ")
        rayleigh = rayleigh_from_ratio(zeta, f1, f2)

    if o["initial"] not in INITIAL:
        raise InputError(f"{where} initial = {o['initial']!r}: must be 'rest' (u = v = 0) or 'static' "
                         "(u = the static solution for the loads at t = 0, v = 0)")
    if not isinstance(o["nonlinear"], bool):
        raise InputError(f"{where} nonlinear = {o['nonlinear']!r}: must be true or false")
    if o["newton"] not in NEWTON:
        raise InputError(f"{where} newton = {o['newton']!r}: must be 'modified' (tangent factorised once per step), "
                         "'keep' (kept across steps while Newton converges fast: small motions) or 'full' "
                         "(refactorised every iteration)")
    ratio = _number(where, "refactor_ratio", o["refactor_ratio"], 0.0, strict=True)
    if ratio >= 1.0:
        raise InputError(f"{where} refactor_ratio = {ratio!r}: must be in (0, 1), e.g. 0.1")
    mi = o["max_iterations"]
    if isinstance(mi, bool) or not isinstance(mi, int) or mi < 1:
        raise InputError(f"{where} max_iterations = {mi!r}: must be a whole number >= 1 (default 20)")
    rtol = _number(where, "rtol", o["rtol"], 0.0)
    atol = _number(where, "atol", o["atol"], 0.0)
    if rtol == 0.0 and atol == 0.0:
        raise InputError(f"{where} rtol = 0 and atol = 0: no residual meets that; give rtol (e.g. 1e-8) or atol (N)")

    field_steps: tuple[int, ...] = ()
    if o["field_every"] is not None and o["field_times"] is not None:
        raise InputError(f"{where}: give field_every or field_times, not both")
    if o["field_every"] is not None:
        fe = o["field_every"]
        if isinstance(fe, bool) or not isinstance(fe, int) or fe < 1:
            raise InputError(f"{where} field_every = {fe!r}: must be a whole number of steps >= 1")
        field_steps = tuple(range(0, n_steps + 1, fe))
    elif o["field_times"] is not None:
        ft = o["field_times"]
        if not isinstance(ft, list) or not ft:
            raise InputError(f"{where} field_times = {ft!r}: give a list of times in s, e.g. [0.1, 0.5, 1.0]")
        steps = []
        for t in ft:
            t = _number(where, "field_times entry", t, 0.0)
            if t > n_steps * dt * (1 + 1e-12):
                raise InputError(f"{where} field_times entry {t!r} s is after t_end = {n_steps * dt!r} s")
            steps.append(int(round(t / dt)))
        field_steps = tuple(sorted(set(steps)))
    ff = o["field_file"]
    if ff is not None and not (isinstance(ff, str) and ff.endswith(".xdmf")):
        raise InputError(f"{where} field_file = {ff!r}: give a path ending in .xdmf")
    return Settings(scheme, dt, n_steps, rayleigh, o["initial"], o["nonlinear"], o["newton"], ratio, mi, rtol,
                    atol, field_steps, ff, dict(raw))


def rayleigh_from_ratio(zeta: float, f1: float, f2: float) -> tuple[float, float]:
    """(alpha 1/s, beta s) with ζ(ω) = alpha/(2ω) + beta ω/2 equal to ``zeta`` at f1 and f2 (Hz)."""
    w1, w2 = 2.0 * math.pi * f1, 2.0 * math.pi * f2
    return 2.0 * zeta * w1 * w2 / (w1 + w2), 2.0 * zeta / (w1 + w2)


# ---------------------------------------------------------------- the discrete system
class _System:
    """Matrices, loads, driven DOFs and the residual of one time step (shared by linear and nonlinear)."""

    def __init__(self, model: ReferenceModel, s: Settings):
        self.model, self.s = model, s
        eb = model.eb
        self.V = eb.V
        case = model.case
        self.patches = [PrescribedPatch(eb, model.interfaces[p.interface], p, linear=not s.nonlinear)
                        for p in case.prescribed]
        self.bcs = list(model.dirichlet) + [bc for p in self.patches for bc in p.bcs]
        marker = self.new_vec()
        marker.set(1.0)
        dfx.set_bc(marker, self.bcs)
        fixed = marker.getArray(readonly=True) == 0.0
        r0, _ = marker.getOwnershipRange()
        self.fixed_rows = (np.nonzero(fixed)[0] + r0).astype(PETSc.IntType)
        self.n_fixed = model.comm.allreduce(int(fixed.sum()))
        marker.destroy()
        self.C = list(model.constraint_vecs)
        self._CtC_inv = (np.linalg.inv(np.array([[ci.dot(cj) for cj in self.C] for ci in self.C]))
                         if self.C else None)
        self.alpha_r, self.beta_r = s.rayleigh
        self.M = assemble_mass(eb, ())
        self.K = assemble_stiffness(eb, ()) if (not s.nonlinear or self.beta_r != 0.0) else None
        self.op = None
        self.force_floor = 0.0
        if s.nonlinear:
            from reference.hyperelastic import SVKOperator

            self.op = SVKOperator(eb, self.bcs)
            self.force_floor = self._internal_force_roundoff()
        # Loads: B_j p_j (Dirichlet rows zero) with their time functions; followers turn with their patch.
        self.dead, self.followers = [], []
        fits = {}
        for ld in case.loads:
            vec = model.interfaces[ld.interface].load_vector(ld.vector6)
            self.zero_fixed(vec)
            if ld.follower and s.nonlinear:
                from reference.finite_motion import PatchFit

                if ld.interface not in fits:
                    fits[ld.interface] = PatchFit(eb, model.interfaces[ld.interface])
                self.followers.append((ld.time, fits[ld.interface], vec))
            else:
                self.dead.append((ld.time, vec))
        self._work = self.new_vec()
        self._work2 = self.new_vec()

    def _internal_force_roundoff(self) -> float:
        """‖f_int‖ (N) of a rigid rotation by 1 rad, which is zero in exact arithmetic.

        The SVK strain ½(FᵀF − I) loses the digits of I: its round-off is ~ε whatever the
        displacement, so ‖f_int‖ cannot be computed more accurately than this value and
        Newton's tolerance is kept above it (10 times, see ``residual_floor``).
        """
        from reference.prescribed_motion import rotation

        X = self.model.eb.owned_node_coordinates()
        n_all = self.model.comm.allreduce(X.shape[0])
        c = self.model.comm.allreduce(X.sum(axis=0)) / max(n_all, 1)
        R = rotation(np.ones(3) / math.sqrt(3.0), 1.0)
        u = self.new_vec()
        u.setArray(((X - c) @ (R - np.eye(3)).T).ravel())
        f = self.op.internal_force(u)
        floor = f.norm()
        u.destroy()
        f.destroy()
        return float(floor)

    def residual_floor(self, u: PETSc.Vec, a_inf: float) -> float:
        """Round-off level of ‖R(u)‖ (N) for a Jacobian of ∞-norm ``a_inf`` (N/m).

        Two sources: the strain round-off (10 × force_floor, independent of u), and the
        cancellation of terms of size ‖J‖‖u‖ (element forces, and inertia forces built from
        differences of displacements divided by βΔt²) down to the net residual:
        4 ε ‖J‖∞ ‖u‖∞ as in reference.algebra.newton / nonlinear_static.
        """
        return max(10.0 * self.force_floor, 4.0 * np.finfo(float).eps * a_inf * u.norm(PETSc.NormType.INFINITY))

    # -------------------------------------------------------- vectors
    def new_vec(self) -> PETSc.Vec:
        return dfx.new_petsc_vec(self.V)

    def zero_fixed(self, vec: PETSc.Vec) -> None:
        """Zero the entries of Dirichlet (held and driven) DOFs."""
        if self.bcs:
            dfx.set_bc(vec, self.bcs)

    def remove_reactions(self, r: PETSc.Vec) -> None:
        """r − C (CᵀC)⁻¹ Cᵀ r: the part of a residual the constraint reactions take away."""
        if self.C:
            mu = self._CtC_inv @ np.array([c.dot(r) for c in self.C])
            for mj, c in zip(mu, self.C):
                r.axpy(-float(mj), c)

    def prescribe(self, t: float, u: PETSc.Vec) -> None:
        """Set the driven DOFs of u to g(t)."""
        for p in self.patches:
            p.displacement(t, u)

    def prescribed_rates(self, t: float, vel: PETSc.Vec, acc: PETSc.Vec) -> None:
        h = self.s.dt / 20.0
        for p in self.patches:
            p.rates(t, h, vel, acc)

    # -------------------------------------------------------- forces (N)
    def external_force(self, t: float, u: PETSc.Vec, out: PETSc.Vec) -> PETSc.Vec:
        """f(t, u) = Σ time_j(t) B_j p_j, follower loads turned by their patch's finite rotation."""
        out.zeroEntries()
        for tf, vec in self.dead:
            a = tf(t)
            if a != 0.0:
                out.axpy(a, vec)
        if self.followers:
            from reference.finite_motion import rotate_nodal

            for tf, fit_obj, vec in self.followers:
                a = tf(t)
                if a != 0.0:
                    rotate_nodal(vec, fit_obj.fit(u).R, self._work2)
                    self.zero_fixed(self._work2)
                    out.axpy(a, self._work2)
        return out

    def internal_force(self, u: PETSc.Vec, out: PETSc.Vec) -> PETSc.Vec:
        """K u (linear) or the SVK internal force (N); rows of Dirichlet DOFs zero."""
        if self.op is not None:
            return self.op.internal_force(u, out)
        self.K.mult(u, out)
        self.zero_fixed(out)
        return out

    def damping_force(self, v: PETSc.Vec, out: PETSc.Vec) -> PETSc.Vec:
        """C v = α M v + β K v (N), all rows."""
        out.zeroEntries()
        if self.alpha_r != 0.0:
            self.M.mult(v, self._work2)
            out.axpy(self.alpha_r, self._work2)
        if self.beta_r != 0.0:
            self.K.mult(v, self._work2)
            out.axpy(self.beta_r, self._work2)
        return out

    # -------------------------------------------------------- energies (J)
    def kinetic_energy(self, v: PETSc.Vec) -> float:
        self.M.mult(v, self._work2)
        return 0.5 * self._work2.dot(v)

    def strain_energy(self, u: PETSc.Vec) -> float:
        if self.op is not None:
            return self.op.energy(u)
        self.K.mult(u, self._work2)
        return 0.5 * self._work2.dot(u)

    # -------------------------------------------------------- matrices
    def _finish(self, A: PETSc.Mat, diagonal: float) -> PETSc.Mat:
        """Dirichlet rows and columns of A replaced by ``diagonal`` on the diagonal; marked symmetric."""
        if self.n_fixed:
            A.zeroRowsColumns(self.fixed_rows, diag=diagonal)
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        return A

    def combination(self, cm: float, ck: float, diagonal: float) -> PETSc.Mat:
        """cm M + ck K with Dirichlet rows/columns of ``diagonal`` (a new matrix)."""
        if self.K is not None and ck != 0.0:
            A = self.K.duplicate(copy=True)
            A.scale(ck)
            A.axpy(cm, self.M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
        else:
            A = self.M.duplicate(copy=True)
            A.scale(cm)
        return self._finish(A, diagonal)

    def destroy(self):
        for A in (self.M, self.K):
            if A is not None:
                A.destroy()


# ---------------------------------------------------------------- one step as a (non)linear problem
class _Step:
    """R(u_{n+1}) of one generalised-α step and its (modified) Newton correction (newton.py protocol)."""

    def __init__(self, sys: _System, s: Settings):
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
        if self.system is not None:
            self.system.destroy()
            self.J.destroy()
        if self._fixed_part is not None:
            self._fixed_part.destroy()


# ---------------------------------------------------------------- histories of interface motion
class _Motions:
    """Interface motion per step: Bᵀu (linear) or the finite rigid fit with a continuous rotation vector."""

    def __init__(self, model: ReferenceModel, nonlinear: bool):
        self.model = model
        self.fits = None
        if nonlinear:
            from reference.finite_motion import PatchFit

            self.fits = {name: PatchFit(model.eb, iface) for name, iface in model.interfaces.items()}
            self.previous = {name: np.zeros(3) for name in self.fits}

    def __call__(self, u: PETSc.Vec) -> dict[str, np.ndarray]:
        if self.fits is None:
            return {name: iface.motion(u) for name, iface in self.model.interfaces.items()}
        out = {}
        for name, fit_obj in self.fits.items():
            fit = fit_obj.fit(u, self.previous[name])
            self.previous[name] = fit.rotvec
            out[name] = fit.motion6
        return out


# ---------------------------------------------------------------- initial state
def _static_initial(sys: _System, s: Settings, say) -> tuple[PETSc.Vec, int, int]:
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


# ---------------------------------------------------------------- the analysis
def integrate(model: ReferenceModel, s: Settings, u0: PETSc.Vec | None = None, v0: PETSc.Vec | None = None,
              extra_loads=(), progress=None) -> AnalysisResult:
    """Run the transient analysis with settings ``s``.

    u0, v0: optional initial displacement (m) and velocity (m/s) Vecs in the layout of
    ``model.eb.V`` (replace initial = "rest"/"static"; driven and held DOFs are reset to
    their prescribed values). The initial acceleration solves M a0 = f(0) − C v0 − f_int(u0)
    (Cᵀa0 = 0, driven DOFs at the prescribed acceleration); it is skipped when that
    right-hand side is exactly zero (at rest and unloaded) or the state is static.
    extra_loads: [(callable t -> scale, Vec of nodal forces in N)], dead loads added to the
    case's (e.g. a modal force M φ sin Ωt in a test).
    """
    say = progress or (lambda msg: None)
    case = model.case
    if case.prescribed and not s.nonlinear:
        check_linear(case.prescribed, s.times, case.source)
    sys = _System(model, s)
    for tf, vec in extra_loads:
        vec = vec.copy()
        sys.zero_fixed(vec)
        sys.dead.append((tf, vec))
    kind = "nonlinear (St. Venant-Kirchhoff)" if s.nonlinear else "linear"
    say(f"transient {kind}: {model.n_dofs} DOFs, {s.scheme.describe()}, dt = {s.dt:g} s, {s.n_steps} steps to "
        f"t = {s.t_end:g} s, {len(sys.C)} interface constraints, {len(sys.patches)} prescribed patch(es)")
    step = _Step(sys, s)
    init_factorizations, init_iterations = 0, 0
    dt, sc = s.dt, s.scheme

    # ---- initial state
    if u0 is not None:
        u = u0.copy()
    elif s.initial == "static":
        u, init_factorizations, init_iterations = _static_initial(sys, s, say)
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
        rhs.axpy(-1.0, sys.damping_force(v, sys._work))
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

    if not s.nonlinear:
        step.factorize(None)
    motions = _Motions(model, s.nonlinear)
    times = s.times
    hist = {name: np.empty((s.n_steps + 1, 6)) for name in model.interfaces}
    for name, m in motions(u).items():
        hist[name][0] = m
    kin = np.empty(s.n_steps + 1)
    strain = np.empty(s.n_steps + 1)
    work = np.zeros(s.n_steps + 1)
    dissip = np.zeros(s.n_steps + 1)
    iterations = np.zeros(s.n_steps + 1, dtype=int)
    kin[0], strain[0] = sys.kinetic_energy(v), sys.strain_energy(u)
    field_steps = set(s.field_steps)
    snapshots = []
    if 0 in field_steps:
        snapshots.append((0.0, u.getArray(readonly=True).copy(), v.getArray(readonly=True).copy()))

    newton = None
    if s.nonlinear:
        from reference.algebra.newton import NewtonFailure, NewtonSolver, format_history

        newton = NewtonSolver(rtol=s.rtol, atol=s.atol, max_iterations=s.max_iterations)
    every = max(1, int(round(s.n_steps / 20)))
    r, du, f_mid, v_mid, Mv, Mv_new, Kv, Kv_new = (sys.new_vec() for _ in range(8))
    damped = bool(sys.alpha_r or sys.beta_r)
    sys.M.mult(v, Mv)
    if sys.beta_r:
        sys.K.mult(v, Kv)
    for n in range(s.n_steps):
        t_new = times[n + 1]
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
            iterations[n + 1] = 1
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
                res = newton.solve(step, u_new, reference=scale)
            except NewtonFailure as exc:
                if step.full:
                    raise _step_failure(n, t_new, s, exc, format_history) from None
                # A stale tangent can fail where a fresh one converges: retry with full Newton.
                u_new.destroy()
                u_new = start.copy()
                step.full = True
                try:
                    res = newton.solve(step, u_new, reference=scale)
                except NewtonFailure as exc2:
                    raise _step_failure(n, t_new, s, exc2, format_history) from None
                finally:
                    step.full = s.newton == "full"
            start.destroy()
            step.residual(u_new, r)       # a, v, f_int, f_ext of the converged u_{n+1}
            iterations[n + 1] = res.iterations
        # accept: energies by the trapezoidal rule (exact balance for average acceleration)
        du.waxpy(-1.0, u, u_new)
        f_mid.waxpy(1.0, fext, step.fext_new)
        work[n + 1] = work[n] + 0.5 * f_mid.dot(du)
        sys.M.mult(step.v_new, Mv_new)
        kin[n + 1] = 0.5 * Mv_new.dot(step.v_new)
        if damped:
            # v̄ᵀ C v̄ with v̄ = (v_n + v_{n+1})/2, from the stored products M v_n (and K v_n)
            v_mid.waxpy(1.0, v, step.v_new)
            v_mid.scale(0.5)
            power = 0.5 * sys.alpha_r * (Mv.dot(v_mid) + Mv_new.dot(v_mid))
            if sys.beta_r:
                sys.K.mult(step.v_new, Kv_new)
                power += 0.5 * sys.beta_r * (Kv.dot(v_mid) + Kv_new.dot(v_mid))
                Kv_new.copy(Kv)
            dissip[n + 1] = dissip[n] + dt * power
        Mv_new.copy(Mv)
        u.destroy()
        u = u_new
        step.a_new.copy(a)
        step.v_new.copy(v)
        if s.nonlinear:
            step.fint_new.copy(fint)
        step.fext_new.copy(fext)
        strain[n + 1] = sys.strain_energy(u)
        for name, m in motions(u).items():
            hist[name][n + 1] = m
        if n + 1 in field_steps:
            snapshots.append((t_new, u.getArray(readonly=True).copy(), v.getArray(readonly=True).copy()))
        if (n + 1) % every == 0 or n + 1 == s.n_steps:
            extra_msg = (f", Newton {iterations[n + 1]} it, {step.factorizations} factorisations"
                         if s.nonlinear else "")
            say(f"time {t_new:.4g}/{s.t_end:.4g} s, step {n + 1}/{s.n_steps}{extra_msg}")
    for vec in (r, du, f_mid, v_mid, Mv, Mv_new, Kv, Kv_new):
        vec.destroy()

    field_file = _write_fields(model, s, snapshots) if snapshots else None
    histories = {name: h for name, h in hist.items()}
    energy0 = kin[0] + strain[0]
    summary = {
        "method": sc.method,
        "scheme": sc.as_dict(),
        "nonlinear": s.nonlinear,
        "dt": dt,
        "t_end": s.t_end,
        "steps": s.n_steps,
        "rayleigh": list(s.rayleigh),
        "initial": "given" if u0 is not None or v0 is not None else s.initial,
        "factorizations": step.factorizations,
        "initial_factorizations": init_factorizations,
        "energy": {"kinetic": kin[-1], "strain": strain[-1], "external_work": work[-1],
                   "damping_dissipation": dissip[-1], "initial": energy0},
    }
    if s.nonlinear:
        summary.update({"newton_iterations": int(iterations.sum()), "newton_iterations_max": int(iterations.max()),
                        "initial_newton_iterations": init_iterations, "newton": s.newton,
                        "internal_force_roundoff": sys.force_floor})
    if field_file:
        summary["field_file"] = field_file
        summary["field_steps"] = len(snapshots)
    extra = {"kinetic_energy": kin, "strain_energy": strain, "external_work": work, "damping_dissipation": dissip}
    if s.nonlinear:
        extra["newton_iterations"] = iterations
    step.destroy()
    sys.destroy()
    for vec in (u, v, a, fint, fext):
        vec.destroy()
    return AnalysisResult("transient", times, "time", histories, summary, extra)


def _step_failure(n, t, s, exc, format_history):
    return ConvergenceError(
        f"transient step {n + 1}/{s.n_steps} (t = {t:.6g} s) did not converge: {exc.reason}; residual history "
        f"{format_history(exc.history)}. Try a smaller dt (--set analysis.dt={s.dt / 2:g}) or more "
        f"max_iterations (now {s.max_iterations})")


def _field_path(model: ReferenceModel, s: Settings) -> str:
    if s.field_file:
        base = os.path.dirname(os.path.abspath(model.case.source))
        return s.field_file if os.path.isabs(s.field_file) else os.path.join(base, s.field_file)
    if model.output_path:
        return os.path.splitext(os.path.abspath(model.output_path))[0] + "_fields.xdmf"
    return os.path.splitext(os.path.abspath(model.case.source))[0] + "_fields.xdmf"


def _write_fields(model: ReferenceModel, s: Settings, snapshots) -> str:
    """u and v at the chosen steps as XDMF (+ its .h5), staged so that the pair appears whole."""
    from core.files import staged_files

    path = _field_path(model, s)
    h5 = os.path.splitext(path)[0] + ".h5"
    eb = model.eb
    entries = []
    for t, ua, va in snapshots:
        uf = eb.function("displacement")
        vf = eb.function("velocity")
        n = ua.size
        uf.x.array[:n] = ua
        vf.x.array[:n] = va
        uf.x.scatter_forward()
        vf.x.scatter_forward()
        entries.append((t, [uf, vf]))
    with staged_files([h5, path], model.comm) as (_, tmp_xdmf):
        dfx.write_xdmf(tmp_xdmf, eb.mesh, entries)
    return path


def run(model: ReferenceModel, progress=None) -> AnalysisResult:
    settings = parse_options(model.case.options, model.case.source)
    return integrate(model, settings, progress=progress)
