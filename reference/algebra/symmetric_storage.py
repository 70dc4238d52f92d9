"""Symmetric block storage (PETSc SBAIJ) of a symmetric AIJ matrix, for the eigen solver.

The eigen solve multiplies by M a few hundred times (the shift-and-invert
operator, M-inner products of the Krylov basis, residuals) and these
products, not the factorisation, set its time: on the 156k-DOF Q2 panel a
product took 33 ms with AIJ storage and 10.6 ms with SBAIJ (the upper block
triangle, the block size of the vector space kept; half the values, one
column index per 3 × 3 block). MatConvert from AIJ with block size 3 goes
through PETSc's generic path (7–9 s per matrix there); this copy builds the
block CSR arrays with numpy/scipy instead (0.6 s).

Collective; works on any number of ranks (each rank keeps its own rows:
global block columns >= the block row).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from petsc4py import PETSc

from core.errors import InputError

__all__ = ["symmetric_combination", "symmetric_copy"]


def symmetric_copy(A: PETSc.Mat) -> PETSc.Mat:
    """A new SBAIJ matrix equal to the symmetric AIJ matrix ``A`` (same layout and block size).

    The upper block triangle of A is taken as it is: A must be symmetric (assembled from a
    symmetric form); the lower triangle is not read.
    """
    _check(A)
    return _upper_sbaij(A, *A.getValuesCSR())


def symmetric_combination(A: PETSc.Mat, B: PETSc.Mat, beta: float) -> PETSc.Mat:
    """A new SBAIJ matrix equal to A + beta B (symmetric AIJ matrices of one layout), e.g. K − σM.

    Where A and B hold the same nonzero pattern on this rank (K and M of one function space), the
    values are combined on the CSR arrays without forming A + beta B as an AIJ matrix (a copy of K
    and a MatAXPY: 0.3 s of 0.6 s on the 48k-DOF Q2 panel); otherwise through MatAXPY.
    """
    _check(A)
    _check(B)
    if A.getSizes() != B.getSizes() or A.getBlockSize() != B.getBlockSize():
        raise InputError(f"symmetric storage: A + beta B needs one layout, got {A.getSizes()} and {B.getSizes()}")
    ai, aj, av = A.getValuesCSR()
    bi, bj, bv = B.getValuesCSR()
    same = int(np.array_equal(ai, bi) and np.array_equal(aj, bj))
    comm = A.getComm()
    if comm.tompi4py().allreduce(same) == comm.getSize():     # every rank, or none (the MatAXPY is collective)
        return _upper_sbaij(A, ai, aj, av + float(beta) * bv)
    del ai, aj, av, bi, bj, bv
    C = A.duplicate(copy=True)
    C.axpy(float(beta), B, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    try:
        return _upper_sbaij(C, *C.getValuesCSR())
    finally:
        C.destroy()


def _check(A: PETSc.Mat) -> None:
    typ = A.getType()
    if typ not in ("seqaij", "mpiaij"):
        raise InputError(f"symmetric storage: matrix type {typ!r}: an AIJ matrix (seqaij or mpiaij) is expected")
    (n_local, n_global), (m_local, m_global) = A.getSizes()
    if n_global != m_global or n_local != m_local:
        raise InputError(f"symmetric storage: a square matrix with equal row and column layouts is expected, got "
                         f"{A.getSizes()}")


def _upper_sbaij(A: PETSc.Mat, ai, aj, av) -> PETSc.Mat:
    """The SBAIJ matrix of the upper block triangle of this rank's CSR rows (ai, aj, av) of A's layout."""
    bs = A.getBlockSize()
    n_local = A.getLocalSize()[0]
    n_global = A.getSize()[0]
    r0, r1 = A.getOwnershipRange()                    # ai, aj, av: this rank's rows, global columns
    rows = np.repeat(np.arange(r0, r1, dtype=np.int64), np.diff(ai))
    keep = (aj // bs) >= (rows // bs)
    counts = np.bincount(rows[keep] - r0, minlength=n_local)
    upper = sp.csr_matrix((av[keep], aj[keep], np.concatenate([[0], np.cumsum(counts)])), shape=(n_local, n_global))
    blocks = upper.tobsr(blocksize=(bs, bs))
    blocks.sort_indices()
    S = PETSc.Mat().createSBAIJ(A.getSizes(), bs, csr=(blocks.indptr.astype(PETSc.IntType),
                                                       blocks.indices.astype(PETSc.IntType),
                                                       np.ascontiguousarray(blocks.data).reshape(-1)),
                                comm=A.getComm())
    S.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    return S
