"""Block shift-and-invert Lanczos for K x = λ M x (K, M symmetric, M positive definite): the lowest eigenpairs.

Why a block method. A sparse direct solve with one right-hand side streams
the whole Cholesky factor through memory for two triangular sweeps, and is
memory-bound; with a block of b right-hand sides (MUMPS's MatMatSolve) the
factor is read once for all of them. On the 48k-DOF Q2 panel one solve took
421 ms and a block of 20 took 1131 ms, 57 ms a column (7.4× less; measured
on a loaded machine, reference/algebra/block_lanczos.py's bench:
``bench/bench_reduction.py``). SLEPc's Krylov–Schur applies the operator to
one vector at a time (53 solves and 275 products with K or M for 20 modes),
so its time is bounded below by one solve per basis vector; this method
needs a few block solves.

The method. With σ below the wanted eigenvalues and A = K − σM positive
definite (one Cholesky factorisation), the operator Op = A⁻¹M is
self-adjoint in the M inner product and has eigenvalues θ = 1/(λ − σ), the
largest for the lowest λ. From a block V₀ (b columns, M-orthonormal and
M-orthogonal to the deflation space R) the block Krylov space
span{V₀, Op V₀, Op² V₀, ...} is built block by block,

    W = Op V_j = A⁻¹ (M V_j)     (one MatMatSolve; M V_j is kept from step j)
    W ← W − Σ_i V_i (V_iᵀ M W) − R (Rᵀ M W), twice (classical Gram–Schmidt with
        reorthogonalisation, in the M inner product; the coefficients
        V_iᵀ M W = (M V_i)ᵀ W from the kept M V, so each pass reads V and M V
        once; then one product M W of the projected block)
    W = V_{j+1} L_jᵀ             (Cholesky of WᵀMW: M-orthonormal block)

and the coefficients form the block tridiagonal H = VᵀM Op V of the Krylov
space, whose eigenpairs (θ, y) give the Ritz pairs λ = σ + 1/θ, x = V y. The
residual of the operator, Op x − θ x = V_{k+1} L_k (the last block of y),
costs nothing: ‖Op x − θ x‖_M / |θ| = ‖L_k y_last‖ / |θ| is SLEPc's relative
error estimate of the transformed problem ("rel" test), and the iteration
stops when the n wanted pairs are all below ``tol``. The caller checks the
residual of the original pencil, ‖K x − λ M x‖ / (|λ| ‖x‖), as for SLEPc's
pairs.

The starting block is pseudo-random but a function of the node coordinates
only (``start``), so a run gives the same numbers on any number of ranks up to
round-off; random, not smooth, so that no symmetry of a body can make it
orthogonal to a wanted mode.

PETSc, numpy; no SLEPc, no DOLFINx.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from petsc4py import PETSc

from core.errors import ConvergenceError, InputError, NumericalError
from reference.algebra.direct import DirectSolver
from reference.algebra.symmetric_storage import symmetric_combination

__all__ = ["BlockLanczosResult", "basis_columns", "block_lanczos", "dense_matrix", "mat_times_block", "start_block"]

# The block grows the Krylov space until n pairs converge or the basis reaches this many times n columns.
MAX_BASIS_FACTOR = 12
# ... and at least this many blocks (a few wanted pairs need a few blocks, whatever n)
MIN_BLOCKS = 16
# Columns of a new block whose M-norm after orthogonalisation fell below this fraction of the norm before
# are dependent on the basis and dropped (an invariant subspace was found, or round-off).
DEPENDENT = 1e-10


@dataclass(frozen=True, eq=False)
class BlockLanczosResult:
    """The n lowest eigenpairs above the shift (more where ``cluster_tol`` completes a repeated n-th one),
    ascending; vectors M-normalised.

    estimates: ‖Op x − θ x‖_M/|θ| of each pair (the transformed problem's relative residual)
    steps: block steps; solves: right-hand sides solved (columns of all blocks); basis: final basis size
    mass_vectors: (n_local, k) M x of each returned vector, from the kept products M V (each block's
             product with M, computed after its orthogonalisation, combined as V is: round-off, no recurrence)
    timings: seconds of forming K − σM (its symmetric copy), the factorisation, the block solves, the
             products with M and the rest (orthogonalisation, Rayleigh–Ritz, the Ritz vectors)
    """

    eigenvalues: np.ndarray
    vectors: list = field(repr=False)
    estimates: np.ndarray
    steps: int
    solves: int
    basis: int
    timings: dict = field(default_factory=dict)
    mass_vectors: np.ndarray | None = field(default=None, repr=False)


def start_block(coords: np.ndarray, b: int) -> np.ndarray:
    """(3 n_nodes, b) pseudo-random values in [−1, 1] that depend on the node coordinates (m) only.

    coords: (n_nodes, 3) coordinates of this rank's displacement nodes in DOF order. A hash of
    the coordinates (the fractional part of a large multiple of a sine) per component and column:
    the same number for the same node on every partition.
    """
    coords = np.asarray(coords, dtype=float)
    scale = max(float(np.abs(coords).max(initial=0.0)), 1e-300)
    x = coords / scale
    out = np.empty((3 * x.shape[0], b))
    for j in range(b):
        for k in range(3):
            a = np.array([12.9898, 78.233, 37.719]) * (1.0 + 0.618 * j + 0.271 * k)
            h = np.sin(x @ a + 1.3 * j + 2.1 * k) * 43758.5453
            out[k::3, j] = 2.0 * (h - np.floor(h)) - 1.0
    return out


def dense_matrix(comm, local: np.ndarray, n_global: int) -> PETSc.Mat:
    """A PETSc dense Mat on ``comm`` with this rank's rows ``local`` (n_local, b), copied; n_global rows in all."""
    n_local, b = local.shape
    D = PETSc.Mat().createDense([[n_local, n_global], [PETSc.DECIDE, b]], comm=comm)
    D.setUp()
    D.getDenseArray()[:] = local
    D.assemble()
    return D


def mat_times_block(A: PETSc.Mat, X: np.ndarray) -> np.ndarray:
    """A X for this rank's rows ``X`` (n_local, b) of a block of vectors: one MatMatMult with a dense copy.

    The matrix is read once for all b columns: on the 156k-DOF Q2 panel an AIJ M times 20 columns took
    0.26 s, 13 ms a column, against 31 ms a product of the SBAIJ copy with one Vec and 63 ms of the AIJ
    matrix (one run on a loaded machine; an SBAIJ MatMatMult took 0.37 s).
    """
    D = dense_matrix(A.getComm(), X, A.getSize()[1])
    P = A.matMult(D)
    out = P.getDenseArray().copy()
    D.destroy()
    P.destroy()
    return out


class _Products:
    """Block products on the local rows: M X, A⁻¹ X (MatMatSolve) and inner products Xᵀ Y summed over ranks."""

    def __init__(self, M: PETSc.Mat, solver: DirectSolver):
        self.M, self.solver = M, solver
        self.seconds = {"solves": 0.0, "products": 0.0}
        self.comm = M.getComm()
        self.n_global = M.getSize()[0]
        self.factor = solver.ksp.getPC().getFactorMatrix()
        self.mpi = self.comm.tompi4py()

    def mult_M(self, X: np.ndarray) -> np.ndarray:
        t = time.perf_counter()
        out = mat_times_block(self.M, X)
        self.seconds["products"] += time.perf_counter() - t
        return out

    def solve(self, B: np.ndarray) -> np.ndarray:
        t = time.perf_counter()
        D = dense_matrix(self.comm, B, self.n_global)
        X = D.duplicate()
        self.factor.matSolve(D, X)
        out = X.getDenseArray().copy()
        D.destroy()
        X.destroy()
        self.seconds["solves"] += time.perf_counter() - t
        return out

    def dot(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        return self.mpi.allreduce(X.T @ Y)


def basis_columns(n: int, b: int, n_global: int, n_deflation: int = 0) -> int:
    """The most basis columns block_lanczos may build for n pairs in blocks of b (it keeps them and their
    products with M: 2 × 8 bytes × (this + b) per local row at most)."""
    return min(max(MAX_BASIS_FACTOR * n, MIN_BLOCKS * b), n_global - n_deflation)


def _wanted(shift: float, theta: np.ndarray, n: int, cluster_tol: float | None) -> int:
    """How many of the Ritz values ``theta`` (descending: λ = σ + 1/θ ascending) to converge for n wanted:
    n, and with ``cluster_tol`` the rest of a repeated eigenvalue that the n-th one starts (λ relatively
    within cluster_tol of the one before, as reduction.eigen.complete_cluster)."""
    m = min(n, len(theta))
    if cluster_tol is None:
        return m
    lam = shift + 1.0 / np.where(theta > 0, theta, np.nan)
    while 0 < m < len(theta) and abs(lam[m] - lam[m - 1]) <= cluster_tol * abs(lam[m - 1]):
        m += 1
    return m


def block_lanczos(K: PETSc.Mat, M: PETSc.Mat, n: int, *, shift: float, start: np.ndarray,
                  deflation=(), tol: float = 1e-10, block: int | None = None, prefix: str = "nomo_eigen_",
                  solver_options: dict | None = None, progress=None,
                  cluster_tol: float | None = None, max_steps: int | None = None) -> BlockLanczosResult:
    """The ``n`` eigenpairs of K x = λ M x nearest above ``shift`` (see the module docstring); with
    ``cluster_tol``, more where the n-th eigenvalue is repeated: the rest of its eigenspace (the Ritz
    values relatively within cluster_tol of each other), converged like the n.

    start:      (n_local, ≥ block) starting values (:func:`start_block`)
    deflation:  PETSc Vecs R, M-orthonormal, to keep the eigenvectors M-orthogonal to (rigid modes)
    block:      columns per block (default n + 4, at most the columns of ``start``)
    prefix:     options prefix of the factorisation of K − σM (a MUMPS Cholesky, reference.algebra.direct)
    max_steps:  block solves at most (None: until the basis reaches basis_columns)
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InputError(f"block Lanczos: number of pairs n = {n!r} must be a whole number >= 1")
    n = int(n)
    b = int(block) if block is not None else n + 4
    start = np.asarray(start, dtype=float)
    n_local = M.getLocalSize()[0]
    if start.ndim != 2 or start.shape[0] != n_local or start.shape[1] < b or b < 1:
        raise InputError(f"block Lanczos: start block of shape {start.shape} must be ({n_local}, >= {b})")
    n_global = M.getSize()[0]
    t_start = time.perf_counter()
    As = symmetric_combination(K, M, -float(shift))  # MUMPS reads the upper triangle: half the entries to convert
    solver = None
    t_shifted = time.perf_counter() - t_start
    try:
        solver = DirectSolver(As, prefix=prefix + "block_", options=solver_options)
        t_factor = time.perf_counter() - t_start - t_shifted
        ops = _Products(M, solver)
        R = np.column_stack([r.getArray(readonly=True) for r in deflation]) if deflation else np.zeros((n_local, 0))
        MR = ops.mult_M(R) if R.shape[1] else R
        max_basis = basis_columns(n, b, n_global, R.shape[1])
        # the basis and its products with M, preallocated (columns [0, m) in use)
        Vbuf = np.empty((n_local, max_basis + b), order="F")
        MVbuf = np.empty((n_local, max_basis + b), order="F")
        m = 0
        blocks: list[tuple[int, int]] = []          # column ranges of each block in V
        H = np.zeros((0, 0))                        # VᵀM Op V (symmetric block tridiagonal, kept full)
        W = start[:, :b].copy()
        steps = solves = 0
        while True:
            # M-orthogonalise W against R and V (classical Gram–Schmidt, two passes), the coefficients
            # from the kept products, (MV)ᵀW = VᵀMW; then one product M W of the result
            V, MV = Vbuf[:, :m], MVbuf[:, :m]
            coef, coef_r = np.zeros((m, W.shape[1])), np.zeros((R.shape[1], W.shape[1]))
            for _ in range(2):
                if R.shape[1]:
                    c = ops.dot(MR, W)
                    W -= R @ c
                    coef_r += c
                if m:
                    c = ops.dot(MV, W)
                    W -= V @ c
                    coef += c
            removed = np.einsum("ij,ij->j", coef, coef) + np.einsum("ij,ij->j", coef_r, coef_r)
            MW = ops.mult_M(W)
            G = ops.dot(W, MW)
            G = 0.5 * (G + G.T)
            # the M-norms of W before the projections: what is left plus what was removed (R, V M-orthonormal)
            norm0 = np.sqrt(np.maximum(np.diag(G) + removed, 0.0))
            w, Q = np.linalg.eigh(G)
            keep = w > (DEPENDENT * max(norm0.max(initial=0.0), 1e-300)) ** 2
            if not keep.any():
                raise ConvergenceError(f"block Lanczos: the Krylov space is exhausted at {m} vectors "
                                       f"with fewer than {n} converged pairs (deflation too large?)")
            T = Q[:, keep] / np.sqrt(w[keep])       # W T is M-orthonormal; W = (W T) Lᵀ, Lᵀ = T⁺
            Lt = np.linalg.pinv(T)                  # (kept, b): the block's coefficients on the new vectors
            Wn, MWn = W @ T, MW @ T
            if blocks:
                # the coefficients of Op V_last: on V (coef) and on the new block (Lt)
                j0, j1 = blocks[-1]
                size = m + Wn.shape[1]
                Hn = np.zeros((size, size))
                Hn[:m, :m] = H
                Hn[:m, j0:j1] = coef
                Hn[j0:j1, :m] = coef.T
                H = Hn
                H[m:, j0:j1] = Lt
                H[j0:j1, m:] = Lt.T
            else:
                H = np.zeros((Wn.shape[1], Wn.shape[1]))
            blocks.append((m, m + Wn.shape[1]))
            Vbuf[:, m:m + Wn.shape[1]] = Wn
            MVbuf[:, m:m + Wn.shape[1]] = MWn
            m += Wn.shape[1]
            # Rayleigh–Ritz on the basis before the newest block (its Op image is not known yet)
            if len(blocks) >= 2:
                j0, j1 = blocks[-1]
                Hk = H[:j0, :j0]
                theta, Y = np.linalg.eigh(0.5 * (Hk + Hk.T))
                order = np.argsort(-theta)
                want = _wanted(shift, theta[order], n, cluster_tol)
                order = order[:want]
                theta, Y = theta[order], Y[:, order]
                # Op x − θ x = V_new (L y_last): M-norm ‖L y_last‖ with the last block of y
                p0, p1 = blocks[-2]
                est = np.linalg.norm(H[j0:j1, p0:p1] @ Y[p0:p1, :], axis=0) / np.abs(theta)
                n_conv = int(np.sum(est <= tol)) if len(theta) >= n else 0
                if progress:
                    progress(f"eigen (block Lanczos): step {steps}, basis {j0}, {min(n_conv, want)}/{max(want, n)} "
                             "pairs converged")
                if len(theta) >= n and np.all(est <= tol) and np.all(theta > 0):
                    break
                if m >= max_basis or (max_steps is not None and steps >= max_steps):
                    raise ConvergenceError(f"block Lanczos did not converge: {n_conv} of {max(want, n)} pairs after {steps} "
                                           f"block steps with a basis of "
                                           f"{m} vectors (largest estimate {est.max():.1e}, tol {tol:.0e})")
            # the next block: Op V_last
            j0, j1 = blocks[-1]
            W = ops.solve(MVbuf[:, j0:j1])
            steps += 1
            solves += j1 - j0
        X = Vbuf[:, :Hk.shape[0]] @ Y
        MX = MVbuf[:, :Hk.shape[0]] @ Y
        lam = float(shift) + 1.0 / theta
        order = np.argsort(lam)
        vecs = []
        for j in order:
            v = K.createVecRight()
            v.setArray(X[:, j])
            vecs.append(v)
        if not np.all(np.isfinite(lam)):
            raise NumericalError(f"block Lanczos: non-finite eigenvalues {lam}")
        total = time.perf_counter() - t_start
        timings = {"shifted matrix": t_shifted, "factorisation": t_factor, **ops.seconds}
        timings["other"] = total - sum(timings.values())
        return BlockLanczosResult(lam[order], vecs, est[order], steps, solves, m, timings,
                                  np.ascontiguousarray(MX[:, order]))
    finally:
        if solver is not None:
            solver.destroy()
        As.destroy()
