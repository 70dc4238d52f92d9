"""Eigenmodes of K φ = ω² M φ: SLEPc, or block shift-and-invert Lanczos.

Two methods on one direct Cholesky factorisation (MUMPS) of K − σM:
"krylovschur": SLEPc's Krylov–Schur with shift-and-invert, one solve per
basis vector (supported bodies, and wherever asked for); "block" (the default
for free bodies): reference.algebra.block_lanczos, whose solves take a block
of right-hand sides at once. For free bodies the six analytic rigid-body modes
are deflated, so the elastic modes come out M-orthogonal to them. Each pair is
checked by its residual ‖Kφ − λMφ‖/(|λ| ‖φ‖) (:func:`pencil_residuals`, K and M
each multiplied with all modes as one block); non-convergence raises
ConvergenceError naming how many pairs converged.

Solver options are a PETSc options dict under a prefix (default
``nomo_eigen_``); the defaults are in :data:`DEFAULT_OPTIONS` and any of them
can be overridden through PETSC_OPTIONS, e.g. ``PETSC_OPTIONS="-nomo_eigen_eps_tol 1e-12"``
(SLEPc's method; the block method takes ``eps_tol``, ``eps_max_it`` (block steps) and the MUMPS
ordering from ``options``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError
from core.input_checks import available_memory_bytes
from reference.algebra.block_lanczos import basis_columns, block_lanczos, mat_times_block, start_block
from reference.algebra.eigen import EigenProblem, EigenSolver
from reference.algebra.symmetric_storage import symmetric_copy

DEFAULT_OPTIONS: dict[str, object] = {
    "eps_type": "krylovschur",
    "eps_tol": 1e-10,
    "eps_max_it": 300,
    "st_type": "sinvert",
    "st_ksp_type": "preonly",
    "st_pc_type": "cholesky",
    "st_pc_factor_mat_solver_type": "mumps",
    # MUMPS ordering SCOTCH (7=3) gave the fastest solves (all orderings within ±15 %, 147k-DOF panel).
    "st_mat_mumps_icntl_7": 3,
}
# Shift σ = −(2π·1 Hz)²: keeps K − σM positive definite for free bodies (Cholesky works)
# and sits below every elastic eigenvalue, so the nearest eigenvalues are the lowest.
DEFAULT_SHIFT = -(2.0 * math.pi) ** 2
# Storage of K and M inside the solve: "sbaij" (a symmetric block copy, reference.algebra.symmetric_storage:
# the products with M, not the factorisation, dominate; 3.2x faster on the 156k-DOF Q2 panel)
# or "aij" (the matrices as given).
STORAGES = ("sbaij", "aij")
DEFAULT_STORAGE = "sbaij"
# "krylovschur": SLEPc, one solve per basis vector; "block": block Lanczos (reference/algebra/block_lanczos.py),
# MUMPS solves of a block of right-hand sides at once. The default for a free body (rigid modes deflated, the
# node coordinates given, M positive definite) is the block method: on the 156k-DOF panel (20 modes, tol 1e-10)
# it took 1.43x the bound of one factorisation plus one solve per mode, SLEPc 2.27x, with the machine alone
# (`bench/bench_reduction.py --skip-reduce --touch-gb 3`; docs/mode-sets.md).
# Every other problem (supported bodies, constraints) stays with SLEPc.
METHODS = ("krylovschur", "block")
DEFAULT_METHOD = "block"
# Columns per block of the block method: on the 30k-DOF panel (20 modes, tol 1e-10; a loaded machine, so
# read ratios to the factorisation time F) 8 columns took 13 steps (104 solves, 3.9 F), 12 took 11 (132,
# 3.9 F), 16 took 10 (160, 4.4 F); 40 did not converge within 12n basis vectors.
BLOCK_SIZE = 8
# Largest accepted relative residual ||Kx - λMx|| / (|λ| ||x||) of a returned pair.
RESIDUAL_LIMIT = 1e-6
# A computed mode below this frequency is a rigid-body mode (or a mechanism).
RIGID_FREQUENCY_HZ = 1e-3


# Eigenvalues this close (relative) are one repeated eigenvalue (a double bending mode of a square
# section on a symmetric mesh splits by round-off, ~1e-12; an asymmetric mesh splits it by 1e-5 and more).
CLUSTER_TOL = 1e-8


def complete_cluster(eigenvalues, n: int) -> int:
    """How many of the ascending ``eigenvalues`` to return for n asked: n, plus the rest of an eigenspace that n cuts.

    A repeated eigenvalue's eigenvectors are any basis of its eigenspace; returning part of it would make the
    mode set depend on the solver's arbitrary choice (and differ between runs and rank counts).
    """
    m = min(n, len(eigenvalues))
    while 0 < m < len(eigenvalues) and abs(eigenvalues[m] - eigenvalues[m - 1]) <= CLUSTER_TOL * abs(eigenvalues[m - 1]):
        m += 1
    return m


@dataclass(frozen=True)
class EigenResult:
    """Eigenpairs in ascending order; vectors are M-normalised (φᵀMφ = 1)."""

    eigenvalues: np.ndarray          # ω² in (rad/s)²
    vectors: list = field(repr=False)  # PETSc.Vec each
    residuals: np.ndarray            # relative residual ‖Kφ − λMφ‖/(|λ| ‖φ‖) of each pair (pencil_residuals)
    iterations: int
    n_converged: int
    method: str = "krylovschur"      # the method that solved it (METHODS)
    mass_vectors: np.ndarray | None = field(default=None, repr=False)   # (n_local, m) M φ (block method), or None

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Frequencies √ω² / 2π (Hz), one per eigenvalue; 0 where ω² < 0."""
        return np.sqrt(np.clip(self.eigenvalues, 0.0, None)) / (2.0 * math.pi) * np.sign(self.eigenvalues)


def vecs_block(vectors) -> np.ndarray:
    """(n_local, m) copy of this rank's rows of the PETSc Vecs ``vectors``."""
    return np.column_stack([v.getArray(readonly=True) for v in vectors])


def pencil_residuals(K: PETSc.Mat, M: PETSc.Mat, eigenvalues, vectors, mass_vectors=None) -> np.ndarray:
    """The relative residual ‖K x − λ M x‖ / (|λ| ‖x‖) (2-norms) of each pair (λ, x) of the pencil.

    The check every eigen solve of nomo applies to its pairs (the formula of SLEPc's relative error).
    K and M are each multiplied with all vectors as one block (reference.algebra.block_lanczos.mat_times_block:
    the matrix read once, not once per pair: 20 pairs on the 156k-DOF panel 0.5 s instead of 2.5 s).
    mass_vectors: (n_local, m) M x where the solver has them (the block method's kept products), else None.
    """
    lam = np.asarray(eigenvalues, dtype=float)
    if len(lam) == 0:
        return np.zeros(0)
    X = vecs_block(vectors)
    MX = mat_times_block(M, X) if mass_vectors is None else mass_vectors
    R = mat_times_block(K, X) - MX * lam
    mpi = K.getComm().tompi4py()
    r2, x2 = mpi.allreduce(np.stack([np.einsum("ij,ij->j", R, R), np.einsum("ij,ij->j", X, X)]))
    return np.sqrt(r2) / (np.abs(lam) * np.sqrt(x2))


def solve_eigen(
    K: PETSc.Mat,
    M: PETSc.Mat,
    n: int,
    *,
    deflation=(),
    shift: float = DEFAULT_SHIFT,
    options: dict | None = None,
    prefix: str = "nomo_eigen_",
    progress=None,
    storage: str = DEFAULT_STORAGE,
    method: str | None = None,
    coords=None,
    timings: dict | None = None,
) -> EigenResult:
    """The ``n`` eigenpairs of K φ = λ M φ nearest above ``shift`` (the lowest ones).

    Where the n-th eigenvalue is repeated, the rest of its eigenspace comes too (:func:`complete_cluster`,
    as far as SLEPc converged it; the block method converges the whole cluster): more than n pairs then.

    deflation: PETSc Vecs spanning a space to exclude (the rigid-body modes of a free body); M-orthonormal
               for the block method.
    progress:  callable(str) for progress lines (rank 0 prints), or None.
    storage:   "sbaij" (symmetric block copies of K and M for the solve) or "aij" (as given); SLEPc only.
    method:    "krylovschur" or "block" (:data:`METHODS`; None: :data:`DEFAULT_METHOD` for a free body, i.e.
               with ``deflation``, ``coords`` and a positive definite M, else "krylovschur"); "block" needs
               ``coords`` and a positive definite M (it has no purification).
    coords:    (n_owned_nodes, 3) node coordinates (m): the block method's starting block is a function of them.
    timings:   a dict that receives the seconds of the solve's phases (SLEPc: "copies", "solve", "residuals";
               block: reference.algebra.block_lanczos's phases, "residuals"), or None.
    """
    if int(n) != n or n < 1:
        raise InputError(f"number of modes n = {n!r}: must be a whole number >= 1 (--n)")
    if storage not in STORAGES:
        raise InputError(f"eigen solve: storage = {storage!r} must be one of {', '.join(STORAGES)}")
    # Purification (one more solve and product per converged vector) removes components in the null
    # space of M. A consistent mass matrix with a positive diagonal (no Dirichlet-zeroed rows) is SPD
    # and has none: skipping it took 27.9 s -> 15.2 s on the 156k-DOF panel (20 modes).
    spd_mass = M.getDiagonal().min()[1] > 0.0
    if method is None:   # the block method where it applies (a free body) and its basis fits, else SLEPc
        method = DEFAULT_METHOD if (coords is not None and spd_mass and len(deflation) > 0
                                    and _block_basis_fits(M, int(n), len(deflation))) else "krylovschur"
    if method not in METHODS:
        raise InputError(f"eigen solve: method = {method!r} must be one of {', '.join(METHODS)}")
    if method == "block" and (coords is None or not spd_mass):
        raise InputError("eigen solve: the block method needs `coords`, the owned node coordinates "
                         "(coords=eb.owned_node_coordinates()), and a positive definite M (no Dirichlet rows); "
                         "give method='krylovschur'")
    n = int(n)
    if method == "block":
        return _solve_block(K, M, n, deflation, shift, {**DEFAULT_OPTIONS, **(options or {})}, prefix, progress,
                            coords, timings if timings is not None else {})
    merged = {**DEFAULT_OPTIONS, **({"eps_purify": 0} if spd_mass else {}), **(options or {})}
    # The user's PETSC_OPTIONS win over these defaults; the solver removes them again after the solve.
    copies = []
    solver = None
    seconds = timings if timings is not None else {}
    t = time.perf_counter()
    try:
        if storage == "sbaij":
            copies = [symmetric_copy(K), symmetric_copy(M)]
        seconds["copies"] = time.perf_counter() - t
        A, B = copies if copies else (K, M)
        problem = EigenProblem(A, B, problem_type="GHEP", which="target_real", target=shift, shift=shift,
                               transform="sinvert", deflation=tuple(deflation))
        solver = EigenSolver(problem, n, prefix=prefix, defaults=merged, progress=progress, label="eigen",
                             hint=f"raise -{prefix}eps_max_it or check the supports")
        t = time.perf_counter()
        solution = solver.solve(vectors_like=K)
        seconds["solve"] = time.perf_counter() - t
        nconv, its, tol = solution.n_converged, solution.iterations, solution.tol
        pairs = sorted(((pair.value.real, pair.vector) for pair in solution.pairs), key=lambda p: p[0])
        pairs = pairs[:complete_cluster([p[0] for p in pairs], n)]
        # the returned pairs only (SLEPc's computeError of every converged pair took two products each)
        t = time.perf_counter()
        residuals = pencil_residuals(K, M, [p[0] for p in pairs], [p[1] for p in pairs])
        seconds["residuals"] = time.perf_counter() - t
        worst = float(residuals.max())
        # SLEPc converges on its own residual estimate; the explicitly computed one can be
        # larger for ill-conditioned pencils (one Q2 hexahedron across a slender bar: 2.5e-8
        # at tol 1e-10). For a symmetric pencil the eigenvalue error goes with the residual
        # squared, so RESIDUAL_LIMIT still means eigenvalues good to ~1e-12.
        if not worst <= max(100.0 * tol, RESIDUAL_LIMIT):
            raise NumericalError(
                f"eigenpairs fail their residual check: max relative residual {worst:.3e} "
                f"(limit {max(100.0 * tol, RESIDUAL_LIMIT):.1e})"
            )
        return EigenResult(
            eigenvalues=np.array([p[0] for p in pairs]),
            vectors=[p[1] for p in pairs],
            residuals=residuals,
            iterations=its,
            n_converged=nconv,
        )
    finally:
        if solver is not None:
            solver.destroy()
        for c in copies:
            c.destroy()


def _block_basis_fits(M: PETSc.Mat, n: int, n_deflation: int) -> bool:
    """Whether the block method's largest basis and its M products (basis_columns) fit in half the memory
    available (over all ranks); SLEPc's basis of max(2n, n + 15) vectors is what core.input_checks.mode_count
    checks, and the block basis may grow to 12n columns. The same answer on every rank (all must agree)."""
    avail = available_memory_bytes()
    cols = basis_columns(n, BLOCK_SIZE, M.getSize()[0], n_deflation) + BLOCK_SIZE
    fits = avail is None or 2 * 8.0 * cols * M.getSize()[0] <= 0.5 * avail
    comm = M.getComm()
    return comm.tompi4py().allreduce(int(fits)) == comm.getSize()


def _solve_block(K, M, n, deflation, shift, options, prefix, progress, coords, timings: dict) -> EigenResult:
    """solve_eigen's block method: block Lanczos, then the residual check of every returned pair."""
    tol = float(options.get("eps_tol", DEFAULT_OPTIONS["eps_tol"]))
    factor_options = {"mat_mumps_icntl_7": options.get("st_mat_mumps_icntl_7", DEFAULT_OPTIONS["st_mat_mumps_icntl_7"])}
    b = BLOCK_SIZE
    start = start_block(np.asarray(coords, dtype=float), b)
    max_steps = int(options.get("eps_max_it", DEFAULT_OPTIONS["eps_max_it"]))     # an iteration: one block step
    res = block_lanczos(K, M, n, shift=shift, start=start, deflation=tuple(deflation), tol=tol, block=b,
                        prefix=prefix, solver_options=factor_options, progress=progress, cluster_tol=CLUSTER_TOL,
                        max_steps=max_steps)
    timings.update(res.timings)
    timings["columns solved"] = res.solves
    # The explicit residual of the original pencil, as for SLEPc's pairs (see solve_eigen).
    t = time.perf_counter()
    residuals = pencil_residuals(K, M, res.eigenvalues, res.vectors, res.mass_vectors)
    timings["residuals"] = time.perf_counter() - t
    limit = max(100.0 * tol, RESIDUAL_LIMIT)
    if not residuals.max() <= limit:
        raise NumericalError(f"eigenpairs fail their residual check: max relative residual {residuals.max():.3e} "
                             f"(limit {limit:.1e})")
    return EigenResult(eigenvalues=np.asarray(res.eigenvalues), vectors=list(res.vectors), residuals=residuals,
                       iterations=res.steps, n_converged=len(res.eigenvalues), method="block",
                       mass_vectors=res.mass_vectors)
