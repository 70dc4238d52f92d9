"""The algebra layer's constrained solve on every rank: a constraint column owned by one rank only.

With k constraint columns split over the ranks as PETSc splits them, a rank may own none (k = 1 on two
ranks); the column matrix's preallocation must then put that rank's entries in the off-diagonal block
(PETSc >= 3.20 rejects a diagonal count wider than the block; this once failed on one rank and hung the
other). Reference: the KKT system of the same matrix and constraint solved densely with numpy.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from reference.algebra.constrained import ConstrainedSystem, unit_vectors
from tests.tolerances import SAFETY, solve_bound

N = 40


def _laplacian(comm):
    """tridiag(−1, 2, −1) + e_N e_Nᵀ (SPD), distributed by rows."""
    A = PETSc.Mat().createAIJ([N, N], nnz=3, comm=comm)
    lo, hi = A.getOwnershipRange()
    for i in range(lo, hi):
        A.setValue(i, i, 2.0 + (1.0 if i == N - 1 else 0.0))
        if i > 0:
            A.setValue(i, i - 1, -1.0)
        if i < N - 1:
            A.setValue(i, i + 1, -1.0)
    A.assemble()
    return A


def test_one_constraint_column_on_any_number_of_ranks(comm):
    A = _laplacian(comm)
    c = unit_vectors(A.createVecRight(), [3])
    system = ConstrainedSystem(A, c, prefix="nomo_test_parallel_")
    f = A.createVecLeft()
    lo, hi = f.getOwnershipRange()
    f.setValues(range(lo, hi), [1.0 + 0.01 * i for i in range(lo, hi)])
    f.assemble()
    try:
        u, lam = system.solve(f)
    finally:
        system.destroy()
    got = np.concatenate(comm.allgather(u.getArray(readonly=True).copy()))
    # The dense KKT system [A e₃; e₃ᵀ 0] of the same numbers, solved by LAPACK.
    dense = np.diag(np.full(N, 2.0)) - np.diag(np.ones(N - 1), 1) - np.diag(np.ones(N - 1), -1)
    dense[-1, -1] += 1.0
    kkt = np.zeros((N + 1, N + 1))
    kkt[:N, :N] = dense
    kkt[3, N] = kkt[N, 3] = 1.0
    rhs = np.concatenate([1.0 + 0.01 * np.arange(N), [0.0]])
    ref = np.linalg.solve(kkt, rhs)[:N]
    # Both are backward-stable solves of one system, κ(KKT) computed: each within κ·1e3ε of the exact one.
    bound = 2 * SAFETY * solve_bound(np.linalg.cond(kkt), np.abs(ref).max())
    assert abs(got[3]) <= bound and np.abs(got - ref).max() <= bound, (np.abs(got - ref).max(), bound)
