"""Many right-hand sides on one factorisation: A X = B for the columns of B at once.

Two ways on the same factor (a KSP 'preonly' whose PC holds a MUMPS Cholesky/LDLᵀ
factor, e.g. reference.algebra.direct.DirectSolver.ksp):

* ``"matsolve"``: the factor's MatMatSolve with B as a dense matrix (MUMPS solves
  all columns in one pass over the factor: one forward/backward sweep with
  a block of right-hand sides, BLAS-3 instead of BLAS-2);
* ``"loop"``: one KSPSolve per column.

Both give the same X to round-off. The measured choice (docs/mode-sets.md:
12 loads on the anti-roll bar) is :data:`DEFAULT_METHOD`.
"""
from __future__ import annotations

from petsc4py import PETSc

from core.errors import InputError, NumericalError

METHODS = ("matsolve", "loop")
DEFAULT_METHOD = "matsolve"


def solve_block(ksp: PETSc.KSP, rhs: list, method: str = DEFAULT_METHOD) -> list:
    """The solutions A⁻¹ b of every Vec b in ``rhs`` (new Vecs), A factorised once in ``ksp``."""
    if method not in METHODS:
        raise InputError(f"block solve: method = {method!r} must be one of {', '.join(METHODS)}")
    rhs = list(rhs)
    if not rhs:
        return []
    A = ksp.getOperators()[0]
    if method == "loop" or len(rhs) == 1:
        out = []
        for b in rhs:
            x = A.createVecRight()
            ksp.solve(b, x)
            if ksp.getConvergedReason() < 0:
                raise NumericalError(f"linear solve failed (KSP reason {ksp.getConvergedReason()})")
            out.append(x)
        return out
    F = ksp.getPC().getFactorMatrix()
    B = _dense_from_vecs(rhs)
    X = B.duplicate()
    F.matSolve(B, X)
    out = []
    for j in range(len(rhs)):
        col = X.getDenseColumnVec(j, mode="r")
        x = A.createVecRight()
        col.copy(x)
        X.restoreDenseColumnVec(j, mode="r")
        out.append(x)
    B.destroy()
    X.destroy()
    return out


def _dense_from_vecs(vecs: list) -> PETSc.Mat:
    v0 = vecs[0]
    n_local, n_global = v0.getLocalSize(), v0.getSize()
    B = PETSc.Mat().createDense([[n_local, n_global], [PETSc.DECIDE, len(vecs)]], comm=v0.getComm())
    B.setUp()
    for j, v in enumerate(vecs):
        col = B.getDenseColumnVec(j, mode="w")
        v.copy(col)
        B.restoreDenseColumnVec(j, mode="w")
    B.assemble()
    return B
