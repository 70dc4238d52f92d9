"""Model B, linear buckling: (K + λ K_geo(σ₀)) φ = 0 for the lowest load factors λ.

σ₀ is the linear-elastic stress of the model-A solution for the case's loads
(at t = 0), so λ multiplies the applied load: λ·load is critical.

Formulation. K is symmetric positive definite on the supported subspace,
K_geo symmetric and indefinite (zero on Dirichlet DOFs), so the pencil is
solved as

    K_geo φ = μ K φ,   μ = −1/λ,

i.e. the standard eigenproblem of K⁻¹K_geo (SLEPc ST "shift" at 0 with K's
Cholesky factorisation as the solve): this is shift-and-invert of
(K, −K_geo) at λ = 0 without ever factorising the singular K_geo. The lowest
positive λ are the most negative μ: exterior eigenvalues, far from the
cluster at μ = 0 that the stiff high modes (and Dirichlet DOFs, μ = 0
exactly) make, so Krylov–Schur finds them in one or two restarts. Positive
μ are negative λ: the load, reversed, buckles the body at |λ|. They are not
in ``buckling_factors``; option ``reverse = true`` computes the n of them
nearest zero (``reverse_buckling_factors``, negative numbers).

Search range and counts (Sturm). A load that compresses nothing (pure
tension) has no negative μ, and a Krylov search for "the most negative" one
then stalls in the cluster at 0. So the spectral radius r = max |μ|
(1/the smallest |λ| of either sign; one cheap exterior solve) comes first,
and the number of factors in (0, max_ratio/r) is counted exactly as the
number of negative eigenvalues of K + (max_ratio/r) K_geo (the inertia of
its LDLᵀ factorisation; :meth:`reference.algebra.constrained.ConstrainedSystem.negative_eigenvalues`).
min(n, that count) factors are computed — fewer than n (none for pure
tension) is reported, not raised. After the solve, the count below the
largest factor found must equal the factors found there (``sturm_check``):
no mode was skipped.

Interface supports (Cᵀu = 0, reference/algebra/constrained.py) restrict the
problem to ker Cᵀ: find φ ∈ ker Cᵀ with K_geo φ − μ K φ ⊥ ker Cᵀ. With the
augmented A = K + γCCᵀ (equal to K on ker Cᵀ) and G = A⁻¹ − Z S⁻¹ Zᵀ
(Z = A⁻¹C, S = CᵀZ; G f is exactly the constrained static solution,
range G = ker Cᵀ, G C = 0), the constrained problem is G K_geo φ = μ φ:
every eigenvector with μ ≠ 0 lies in ker Cᵀ, and the extra μ = 0 ones
(range C) are not buckling modes. The ST's linear solve is replaced by G
(a Python PC around the ConstrainedSystem), so the Krylov space stays in
ker Cᵀ; the start vector is projected there too. Without interface
constraints G = K⁻¹. The Sturm counts use the same restriction:
n₋(K_s on ker Cᵀ) = n₋(K_s + γCCᵀ) − n₋(S).

Checks: each pair's residual ‖G K_geo φ − μ φ‖ / (|μ| ‖φ‖) (the operator
itself: SLEPc's residual of the pencil would include the constraint
reactions), realness of μ, max |Cᵀφ| / ‖φ‖, and the Sturm count.

Options ([analysis]): ``n`` (4), ``tol`` (1e-10), ``max_it`` (500),
``max_ratio`` (1e3), ``sturm_check`` (true), ``reverse`` (false),
``write_modes`` (false), ``modes_file`` (XDMF path, relative to the case
file's folder; default ``<result>_buckling_modes.xdmf`` beside the result
file, or beside the case file without one). Mode shapes are scaled to a
largest displacement component of 1 (m) and written as "times" 0, 1, ... in
ascending λ. SLEPc options: prefix ``nomo_buckling_`` (e.g.
``-nomo_buckling_eps_ncv 40`` in PETSC_OPTIONS).

Summary: ``buckling_factors`` (ascending, positive), ``reverse_buckling_factors``
(with reverse), ``mode_residuals``, ``factors_in_range``, ``search_limit``,
``sturm_check``, ``constraint_violation``, ``modes_file``. The ``interfaces``
are those of the linear solution under the reference load; ``extra``:
buckling_factors and mode_motion_<interface> (n_modes, 6: Bᵀφ of each mode).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError
from reference import dolfinx_compat as dfx
from reference.algebra.constrained import ConstrainedInverse, ConstrainedSystem, inertia_count
from reference.algebra.eigen import EigenProblem, EigenSolver
from reference.geometric_stiffness import GeometricStiffness, stiffened
from reference.model import ReferenceModel
from reference.results import AnalysisResult

DEFAULTS = {"n": 4, "tol": 1e-10, "max_it": 500, "max_ratio": 1e3, "sturm_check": True, "reverse": False,
            "write_modes": False, "modes_file": None}
PREFIX = "nomo_buckling_"


def _start_vector(V, system: ConstrainedSystem) -> PETSc.Vec:
    """A smooth, partition-independent vector projected into ker Cᵀ (so 1 and N ranks start alike)."""
    n_owned = V.dofmap.index_map.size_local
    X = V.tabulate_dof_coordinates()[:n_owned]
    lo = X.min(axis=0) if n_owned else np.full(3, np.inf)
    hi = X.max(axis=0) if n_owned else np.full(3, -np.inf)
    bounds = V.mesh.comm.allgather((lo, hi))  # every rank the same box (a rank may own no node)
    lo = np.min([b[0] for b in bounds], axis=0)
    span = np.max([b[1] for b in bounds], axis=0) - lo
    xi = (X - lo) / np.where(span > 0, span, 1.0)
    w = np.stack([np.sin(1.0 + 2.3 * xi[:, 0] + 1.7 * xi[:, 1] + 3.1 * xi[:, 2] + 0.9 * c) for c in range(3)], axis=1)
    v = dfx.new_petsc_vec(V)
    v.setArray(w.reshape(-1))
    u, _ = system.solve(v)
    return u


def _eigen(Kg: PETSc.Mat, system: ConstrainedSystem, V, nev: int, which: str, *, tol: float, max_it: int,
           label: str, progress=None) -> tuple[list, int]:
    """[(μ, φ)] of G K_geo φ = μ φ for ``which`` (reference.algebra.eigen.WHICH), and the iteration count."""
    # G K_geo is self-adjoint only in the K inner product on ker Cᵀ. Hermitian Lanczos estimates
    # residuals in the B-norm, which do not bound the operator's own 2-norm residual that we check
    # (measured on the Euler column: 1.6e-7 at tol 1e-10); non-Hermitian Krylov–Schur estimates
    # exactly that residual (1e-13) at about the same cost. ST "shift" at 0 with the constrained
    # inverse G as its solve: the operator is G K_geo.
    problem = EigenProblem(Kg, system.A, problem_type="GNHEP", which=which, shift=0.0, transform="shift",
                           inverse=ConstrainedInverse(system), initial_space=(_start_vector(V, system),))
    solver = EigenSolver(problem, nev, prefix=PREFIX, eps_type="krylovschur", tol=tol, max_it=max_it,
                         convergence="rel", progress=progress, label=f"buckling ({label})",
                         what=f"buckling eigensolver ({label})", hint="raise [analysis] max_it or lower n")
    try:
        solution = solver.solve(imaginary=True, vectors_like=system.A)
        pairs = []
        for pair in solution.pairs:
            mu, x, xi = pair.value, pair.vector, pair.imaginary
            # The operator is similar to a symmetric one: eigenvalues are real, vectors real up to round-off.
            if abs(mu.imag) > 1e-8 * abs(mu) or xi.norm() > 1e-6 * x.norm():
                raise NumericalError(f"buckling eigenvalue {mu} ({label}) is not real: K_geo or K is not symmetric")
            pairs.append((mu.real, x))
        return pairs, solution.iterations
    finally:
        solver.destroy()


def spectral_radius(Kg: PETSc.Mat, system: ConstrainedSystem, V, *, tol: float = 1e-10, max_it: int = 500,
                    progress=None) -> float:
    """max |μ| of G K_geo φ = μ φ: 1 / (the smallest |λ| of either sign); 1/N."""
    pairs, _ = _eigen(Kg, system, V, 1, "largest_magnitude", tol=tol, max_it=max_it,
                      label="spectral radius", progress=progress)
    return max(abs(mu) for mu, _ in pairs)


def count_below(K: PETSc.Mat, Kg: PETSc.Mat, constraint_vecs, factor: float) -> int:
    """Number of buckling factors λ in (0, factor) (factor < 0: in (factor, 0)): n₋(K + factor·K_geo) on ker Cᵀ."""
    Ks = stiffened(K, Kg, factor)
    try:
        return inertia_count(Ks, constraint_vecs, PREFIX + "sturm_")
    finally:
        Ks.destroy()


@dataclass
class BucklingModes:
    """Buckling factors (load multipliers, ascending |λ|) of one sign, their modes and checks."""

    factors: list
    vectors: list = field(repr=False)
    residuals: np.ndarray
    iterations: int
    in_range: int               # factors of this sign with |λ| < search_limit (Sturm count)
    search_limit: float         # |λ| searched up to
    sturm_ok: bool | None = None


def solve_buckling(K: PETSc.Mat, Kg: PETSc.Mat, system: ConstrainedSystem, V, n: int, *, sign: int = 1,
                   max_ratio: float = 1e3, tol: float = 1e-10, max_it: int = 500, sturm_check: bool = True,
                   radius: float | None = None, progress=None) -> BucklingModes:
    """The ``n`` buckling factors of sign ``sign`` nearest zero, with λ φ-modes, of (K + λK_geo)φ = 0 on ker Cᵀ.

    K: supported stiffness (N/m); Kg: K_geo of the reference load; system: the
    ConstrainedSystem of K (its A and G). Only |λ| < max_ratio / radius are
    searched, radius = max |μ| = 1/(smallest |λ| of either sign) (computed when
    not given): factors further out are thousands of times the first one and
    physically void, and a search for them in the cluster at μ = 0 stalls. The
    number of factors in range comes first from a Sturm count, so a load that
    cannot buckle the body (sign-wise) gives no factors instead of a stall.
    """
    if radius is None:
        radius = spectral_radius(Kg, system, V, tol=tol, max_it=max_it, progress=progress)
    if radius == 0.0:
        return BucklingModes([], [], np.zeros(0), 0, 0, math.inf, None)
    limit = max_ratio / radius
    in_range = count_below(K, Kg, system.C, sign * limit)
    nev = min(n, in_range)
    if nev == 0:
        return BucklingModes([], [], np.zeros(0), 0, 0, limit, None)
    which = "smallest_real" if sign > 0 else "largest_real"
    pairs, its = _eigen(Kg, system, V, nev, which, tol=tol, max_it=max_it,
                        label="positive factors" if sign > 0 else "reverse factors", progress=progress)
    pairs = sorted((p for p in pairs if sign * p[0] < 0), key=lambda p: sign * p[0])[:nev]
    residuals = []
    for mu, x in pairs:
        y = Kg.createVecLeft()
        Kg.mult(x, y)
        gy, _ = system.solve(y)
        gy.axpy(-mu, x)
        residuals.append(gy.norm() / (abs(mu) * x.norm()))
    factors = [-1.0 / mu for mu, _ in pairs]
    sturm_ok = None
    if sturm_check and factors:
        # No factor below the largest one found may be missing: count those below it (less a margin
        # that keeps a split double mode on one side) and compare with the ones found there.
        probe = abs(factors[-1]) * (1.0 - 1e-6)
        expected = sum(1 for lam in factors if abs(lam) < probe)
        sturm_ok = count_below(K, Kg, system.C, sign * probe) == expected
        if not sturm_ok:
            raise NumericalError(f"buckling: the Sturm count finds a factor below {sign * probe:.6g} that the "
                                 f"eigensolver missed (found {factors}); raise n or lower [analysis] tol")
    return BucklingModes(factors, [p[1] for p in pairs], np.array(residuals), its, in_range, limit, sturm_ok)


def check_options(case) -> dict:
    """The case's [analysis] options with defaults, each checked; errors name the key, the value and the fix."""
    src = case.source
    opts = dict(DEFAULTS)
    for key, value in case.options.items():
        if key not in DEFAULTS:
            raise InputError(f"{src}: [analysis] {key} is not an option of 'buckling' (options: {', '.join(DEFAULTS)})")
        opts[key] = value

    def number(key, ok, hint):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not ok(v):
            raise InputError(f"{src}: [analysis] {key} = {v!r} {hint}")

    n = opts["n"]
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"{src}: [analysis] n = {n!r} must be a whole number >= 1 (the number of buckling modes)")
    m = opts["max_it"]
    if isinstance(m, bool) or not isinstance(m, int) or m < 1:
        raise InputError(f"{src}: [analysis] max_it = {m!r} must be a whole number >= 1")
    number("tol", lambda v: 0.0 < v < 1e-2, "must be a number in (0, 1e-2), e.g. 1e-10")
    number("max_ratio", lambda v: v > 1.0, "must be a number > 1: factors up to max_ratio × the smallest |λ| are "
                                            "searched (e.g. 1e3)")
    for key in ("reverse", "write_modes", "sturm_check"):
        if not isinstance(opts[key], bool):
            raise InputError(f"{src}: [analysis] {key} = {opts[key]!r} must be true or false")
    mf = opts["modes_file"]
    if mf is not None:
        if not isinstance(mf, str) or not mf.endswith(".xdmf"):
            raise InputError(f"{src}: [analysis] modes_file = {mf!r} must be a file name ending in .xdmf")
        opts["write_modes"] = True
    return opts


def _modes_path(model: ReferenceModel, opts: dict) -> str:
    """modes_file (relative: to the case file's folder), else <result stem>_buckling_modes.xdmf beside the result."""
    if opts["modes_file"]:
        path = opts["modes_file"]
        return path if os.path.isabs(path) else os.path.join(os.path.dirname(os.path.abspath(model.case.source)), path)
    stem = os.path.splitext(os.path.abspath(model.output_path or model.case.source))[0]
    return stem + "_buckling_modes.xdmf"


def _normalise(x: PETSc.Vec) -> None:
    """Scale to a largest |component| of 1 with that component positive (a sign every partition agrees on)."""
    i, vmax = x.max()
    j, vmin = x.min()
    x.scale(1.0 / vmax if abs(vmax) >= abs(vmin) else 1.0 / vmin)


def run(model: ReferenceModel, progress=None) -> AnalysisResult:
    """Linear buckling of ``model``'s case: the lowest load factors λ of (K + λ K_geo(σ₀)) φ = 0.

    σ₀ from the linear solution for the loads as written (time functions not applied). InputError
    without loads; NumericalError when the modes fail their residual check; the modes as XDMF with
    write_modes. ``progress``: a callable that takes messages.
    """
    opts = check_options(model.case)
    n = int(opts["n"])
    f = model.load_vector()  # static: loads as written, time functions not applied
    if f.norm() == 0.0:
        raise InputError(f"{model.case.source}: buckling needs [[loads]]: the factors multiply the applied load "
                         "(all loads are zero at t = 0)")
    if progress:
        progress(f"buckling: {model.n_dofs} DOFs, {len(model.constraint_vecs)} interface constraints, n = {n}")
    solver_kw = dict(max_ratio=float(opts["max_ratio"]), tol=float(opts["tol"]), max_it=int(opts["max_it"]),
                     sturm_check=opts["sturm_check"], progress=progress)
    system = model.constrained_system(prefix=PREFIX)
    try:
        u0, lam0 = system.solve(f)
        Kg = GeometricStiffness(model.eb, model.dirichlet).assemble(u0)
        radius = spectral_radius(Kg, system, model.eb.V, tol=solver_kw["tol"], max_it=solver_kw["max_it"])
        modes = solve_buckling(model.K, Kg, system, model.eb.V, n, radius=radius, **solver_kw)
        summary = {"buckling_factors": modes.factors, "mode_residuals": modes.residuals.tolist(),
                   "iterations": modes.iterations, "search_limit": modes.search_limit,
                   "factors_in_range": modes.in_range, "sturm_check": modes.sturm_ok}
        if len(modes.factors) < n:
            summary["note"] = (f"{len(modes.factors)} of {n} positive buckling factors below {modes.search_limit:.6g} "
                               "(max_ratio × the smallest |λ|): the load compresses too little (e.g. pure tension); "
                               "reverse = true gives the factors of the reversed load")
        if opts["reverse"]:
            rev = solve_buckling(model.K, Kg, system, model.eb.V, n, sign=-1, radius=radius, **solver_kw)
            summary["reverse_buckling_factors"] = rev.factors
            summary["reverse_mode_residuals"] = rev.residuals.tolist()
        viol = 0.0
        for x in modes.vectors:
            _normalise(x)
            if system.C:
                viol = max(viol, max(abs(c.dot(x)) for c in system.C) / x.norm())
        summary["constraint_violation"] = viol
        res = np.concatenate([modes.residuals, np.asarray(summary.get("reverse_mode_residuals", []))])
        worst = float(res.max()) if res.size else 0.0
        if not worst <= 1e3 * opts["tol"]:
            raise NumericalError(f"buckling modes fail their residual check: max ‖G K_geo φ − μφ‖/(|μ|‖φ‖) = "
                                 f"{worst:.3e} (tol {opts['tol']:.1e})")
        extra = {"buckling_factors": np.array(modes.factors)}
        for name, iface in model.interfaces.items():
            extra[f"mode_motion_{name}"] = np.array([iface.motion(x) for x in modes.vectors]).reshape(-1, 6)
        if opts["write_modes"] and modes.vectors:
            path = _modes_path(model, opts)
            funcs = [(float(i), [model.eb.function("buckling_mode", x)]) for i, x in enumerate(modes.vectors)]
            dfx.write_xdmf(path, model.eb.mesh, funcs)
            summary["modes_file"] = path
        if progress:
            progress(f"buckling: factors {', '.join(f'{v:.6g}' for v in modes.factors) or 'none'}")
        hist = {name: iface.motion(u0)[None, :] for name, iface in model.interfaces.items()}
        summary["constraint_reactions"] = lam0.tolist()
        Kg.destroy()
    finally:
        system.destroy()
    return AnalysisResult("buckling", np.array([1.0]), "load_factor", hist, summary=summary, extra=extra)
