"""The constrained linear system K u = f, Cᵀu = 0, solved exactly on one SPD factorisation.

Interface supports (reference.supports, reference.interfaces) hold chosen
components of a patch's rigid-body fit Bᵀu: linear constraints Cᵀu = 0 (C:
the chosen columns of B). They are enforced exactly, with a symmetric
positive definite factorisation: K_γ = K + γ C Cᵀ is positive definite
whenever the supports hold the body statically determinate or more, and the
multipliers λ of the k constraints come from the small Schur complement
S = Cᵀ K_γ⁻¹ C:

    u = K_γ⁻¹ (f − C λ),   S λ = Cᵀ K_γ⁻¹ f   =>   Cᵀu = 0 to round-off.

λ are the support reactions (forces N, moments N·m). Also here: the
constrained inverse as a PETSc PC 'python' context (the shift-and-invert
operator of the constrained eigen solves), the 3-2-1 support DOFs on which
six rigid-body modes are independent (inertia relief) and their unit
vectors. PETSc and numpy only.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from core.errors import NumericalError
from reference.algebra.direct import DirectSolver

__all__ = ["RELIEF_REACTION_TOL", "SUPPORT_COND_LIMIT", "ConstrainedInverse", "ConstrainedSystem", "columns_matrix",
           "determinate_support_dofs", "unit_vectors"]


class ConstrainedSystem:
    """Solve K u = f subject to Cᵀu = 0 (interface supports), K already holding Dirichlet rows.

    One SPD factorisation of A = K + γ C Cᵀ (a :class:`~reference.algebra.direct.DirectSolver` under
    ``prefix``), Z = A⁻¹C and the k × k Schur complement S = CᵀZ; without constraints A is K.
    """

    def __init__(self, K: PETSc.Mat, constraint_vecs: list[PETSc.Vec], prefix: str = "nomo_static_",
                 options: dict | None = None):
        self.C = list(constraint_vecs)
        k = len(self.C)
        self.K = K
        if k:
            Cm = columns_matrix(self.C)
            CCt = Cm.matTransposeMult(Cm)
            # γ puts γ C Cᵀ on the scale of K's diagonal: exactness does not depend on it (Schur step).
            diag_k = K.getDiagonal().max()[1]
            diag_c = CCt.getDiagonal().max()[1]
            self.gamma = float(diag_k / diag_c) if diag_c > 0 else 1.0
            self.A = K.duplicate(copy=True)
            self.A.axpy(self.gamma, CCt, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            self.A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
            CCt.destroy()
            Cm.destroy()
        else:
            self.gamma = 0.0
            self.A = K
        self.solver = DirectSolver(self.A, prefix=prefix, options=options)
        self.Z = [self.solver.solve(c) for c in self.C]          # K_γ⁻¹ C
        S = np.array([[ci.dot(zj) for zj in self.Z] for ci in self.C]) if k else np.zeros((0, 0))
        self.S = S

    @property
    def n_constraints(self) -> int:
        """k, the number of constraint vectors c_i."""
        return len(self.C)

    def solve(self, f: PETSc.Vec) -> tuple[PETSc.Vec, np.ndarray]:
        """(u, λ): displacement and constraint reactions for load f."""
        u = self.solver.solve(f)
        if not self.C:
            return u, np.zeros(0)
        rhs = np.array([c.dot(u) for c in self.C])
        lam = np.linalg.solve(self.S, rhs)
        for lj, zj in zip(lam, self.Z):
            u.axpy(-lj, zj)
        return u, lam

    def negative_eigenvalues(self) -> int | None:
        """Negative eigenvalues of K on the supported subspace ker Cᵀ (None without MUMPS' inertia).

        For the augmented A = K + γCCᵀ and S = CᵀA⁻¹C, Sylvester's law of inertia on the KKT matrix
        gives n₋(K on ker Cᵀ) = n₋(A) − n₋(S); n₋(A) is the factorisation's negative-pivot count
        (:meth:`DirectSolver.negative_pivots`). Applied to K + Λ K_geo it counts the buckling factors
        in (0, Λ) (a Sturm sequence check).
        """
        n_a = self.solver.negative_pivots()
        if n_a is None:
            return None
        n_s = int(np.sum(np.linalg.eigvalsh(self.S) < 0.0)) if self.n_constraints else 0
        return n_a - n_s

    def destroy(self):
        """Free the direct solver, the augmented copy A (when there are constraints; else A is the caller's K)
        and the vectors Z; C is the caller's."""
        self.solver.destroy()
        if self.A is not self.K:
            self.A.destroy()
        for z in self.Z:
            z.destroy()
        self.Z = []


def inertia_count(A: PETSc.Mat, constraint_vecs, prefix: str, options: dict | None = None,
                  singular: int | None = None) -> int:
    """n₋(A on ker Cᵀ) from one factorisation (a Sturm count, :meth:`ConstrainedSystem.negative_eigenvalues`).

    singular: returned when A cannot be factorised (an eigenvalue exactly at the shift); None: that raises.
    Without the factorisation's inertia (only MUMPS reports it) a NumericalError names the option to keep.
    """
    try:
        system = ConstrainedSystem(A, list(constraint_vecs), prefix=prefix, options=options)
    except NumericalError:
        if singular is None:
            raise
        return singular
    try:
        n = system.negative_eigenvalues()
    finally:
        system.destroy()
    if n is None:
        raise NumericalError(f"a Sturm count needs the inertia of the factorisation, which only MUMPS reports: "
                             f"keep -{prefix}pc_factor_mat_solver_type mumps")
    return n


def columns_matrix(vecs: list[PETSc.Vec]) -> PETSc.Mat:
    """Sparse N×k matrix whose columns are the (patch-supported, mostly zero) vectors.

    Collective; the rows follow the layout of ``vecs[0]``. Only the nonzero entries are stored.
    """
    v0 = vecs[0]
    n_local, n_global = v0.getLocalSize(), v0.getSize()
    k = len(vecs)
    comm = v0.getComm()
    arrays = [v.getArray(readonly=True) for v in vecs]
    # The k columns are split over the ranks as PETSc splits them; a row's entries in this rank's columns
    # go to the diagonal block, the others to the off-diagonal one. Each count must not exceed its block's
    # width (PETSc >= 3.20 checks: a rank that owns no column has a diagonal block of width 0).
    k_local, _ = PETSc.Sys.splitOwnership(k, comm=comm)
    c0 = comm.tompi4py().exscan(k_local) or 0
    d_nz = np.zeros(n_local, dtype=PETSc.IntType)
    o_nz = np.zeros(n_local, dtype=PETSc.IntType)
    for j, a in enumerate(arrays):
        if c0 <= j < c0 + k_local:
            d_nz += (a != 0.0)
        else:
            o_nz += (a != 0.0)
    M = PETSc.Mat().createAIJ([[n_local, n_global], [k_local, k]], comm=comm)
    M.setPreallocationNNZ((d_nz, o_nz))
    M.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
    r0, _ = v0.getOwnershipRange()
    for j, a in enumerate(arrays):
        rows = np.nonzero(a)[0].astype(PETSc.IntType)
        if rows.size:
            M.setValues(rows + r0, [j], a[rows].reshape(-1, 1))
    M.assemble()
    return M


# Reactions at the 3-2-1 support of a relieved load, relative to ||p||_1: round-off when balanced, i.e. about
# ε·κ(K) (seen: 1.2e-8 on the default 26k-DOF yoke, whose thin bars make K ill-conditioned); a load that is
# not balanced (wrong rigid modes, wrong M) gives O(0.1 .. 1).
RELIEF_REACTION_TOL = 1e-6
# cond of the 6×6 rigid-mode block at the chosen support DOFs above this: not a determinate support.
SUPPORT_COND_LIMIT = 1e8


def determinate_support_dofs(vectors: list) -> list[int]:
    """Six global DOFs on which the six rigid-body modes ``vectors`` are independent: a 3-2-1 support.

    ``vectors``: the rigid-body modes as PETSc Vecs; the DOFs are the same on every rank.
    Pivoted QR of Rᵀ picks the DOFs; each rank proposes its six best, then all ranks pick from the gathered
    candidates in the same way. Holding them fixes the rigid motions and nothing else: a self-equilibrated
    load has zero reactions there, so six sparse unit-vector constraints replace the constraint vectors
    M r_i, whose γ (MR)(MR)ᵀ would be a dense N×N matrix.
    """
    import scipy.linalg

    R = np.column_stack([v.getArray(readonly=True) for v in vectors]) if vectors else np.zeros((0, 6))
    comm = vectors[0].getComm().tompi4py()
    r0, _ = vectors[0].getOwnershipRange()
    if R.shape[0] >= 6:
        _, _, piv = scipy.linalg.qr(R.T, mode="economic", pivoting=True)
        cand = [(int(r0 + i), R[i].tolist()) for i in piv[:6]]
    else:
        cand = [(int(r0 + i), R[i].tolist()) for i in range(R.shape[0])]
    gathered = [c for part in comm.allgather(cand) for c in part]
    gathered.sort(key=lambda c: c[0])             # a partition-independent order before pivoting
    G = np.array([c[1] for c in gathered])
    _, _, piv = scipy.linalg.qr(G.T, mode="economic", pivoting=True)
    chosen = sorted(gathered[i][0] for i in piv[:6])
    block = np.array([dict(gathered)[g] for g in chosen])
    cond = np.linalg.cond(block)
    if not cond < SUPPORT_COND_LIMIT:
        raise NumericalError(f"inertia relief: no statically determinate 3-2-1 support found (cond of the rigid "
                             f"block {cond:.1e}, limit {SUPPORT_COND_LIMIT:.0e})")
    return chosen


def unit_vectors(like: PETSc.Vec, dofs: list[int]) -> list[PETSc.Vec]:
    """Unit vectors e_g (layout of ``like``) for the global DOFs ``dofs``."""
    out = []
    for g in dofs:
        e = like.duplicate()
        e.zeroEntries()
        lo, hi = e.getOwnershipRange()
        if lo <= g < hi:
            e.setValue(g, 1.0)
        e.assemble()
        out.append(e)
    return out


class ConstrainedInverse:
    """PETSc PC 'python' context: y = A⁻¹x subject to Cᵀy = 0, the constrained solve of ``system``.

    The shift-and-invert operator of the constrained eigen solves (modes with interface constraints,
    buckling): SLEPc's spectral transformation applies it instead of a plain factorisation of A.
    """

    def __init__(self, system: ConstrainedSystem):
        self.system = system

    def apply(self, pc, x, y):
        """y = the constrained solution of A y = x, Cᵀy = 0 (PCApply of the Python PC)."""
        u, _ = self.system.solve(x)
        u.copy(y)
        u.destroy()
