"""A direct solver for symmetric positive definite systems: PETSc KSP
'preonly' + Cholesky (MUMPS), options under a prefix, one factorisation for
many right-hand sides.
"""
from __future__ import annotations

from petsc4py import PETSc

from core.errors import NumericalError
from reference.algebra.options import OptionsScope

__all__ = ["DEFAULT_OPTIONS", "DirectSolver"]

DEFAULT_OPTIONS = {
    "ksp_type": "preonly",
    "pc_type": "cholesky",
    "pc_factor_mat_solver_type": "mumps",
    "mat_mumps_icntl_7": 3,   # SCOTCH ordering: the fastest solves of MUMPS's orderings (all within ±15 %)
    "mat_mumps_icntl_24": 1,  # detect null pivots: a singular K is reported, not solved silently
}


class DirectSolver:
    """Factorises A once; ``solve(b)`` for each right-hand side.

    The factorisation is reported as failed (a mechanism, an unsupported
    body) with NumericalError instead of returning garbage.
    """

    def __init__(self, A: PETSc.Mat, prefix: str = "nomo_solve_", options: dict | None = None, spd: bool = True):
        self.A = A
        self.prefix = prefix
        self.ksp = PETSc.KSP().create(A.getComm())
        self.ksp.setOptionsPrefix(prefix)
        merged = {**DEFAULT_OPTIONS, **({} if spd else {"pc_type": "lu"}), **(options or {})}
        self.n_factorisations = 0
        with OptionsScope(prefix, merged):
            self.ksp.setOperators(A)
            self.ksp.setFromOptions()
            try:
                self.ksp.setUp()
            except PETSc.Error as exc:
                raise NumericalError(f"factorisation of the system matrix failed ({exc}): is the body supported?") \
                    from None
        self.n_factorisations = 1
        self._check_null_pivots()

    def _check_null_pivots(self):
        pc = self.ksp.getPC()
        try:
            F = pc.getFactorMatrix()
            infog28 = F.getMumpsInfog(28)  # number of null pivots found
        except (PETSc.Error, AttributeError):
            return
        if infog28 > 0:
            raise NumericalError(
                f"the system matrix is singular: MUMPS found {infog28} null pivot(s) — the supports leave a "
                "mechanism (the body can move rigidly)"
            )

    def negative_pivots(self) -> int | None:
        """Negative pivots of the factorisation (MUMPS INFOG(12)): the negative eigenvalues of A, by
        Sylvester's law of inertia on its LDLᵀ factorisation (PETSc's "cholesky" of a matrix not flagged
        SPD). None when the solver package does not report it (not MUMPS)."""
        try:
            return int(self.ksp.getPC().getFactorMatrix().getMumpsInfog(12))
        except (PETSc.Error, AttributeError):
            return None

    def solve(self, b: PETSc.Vec, x: PETSc.Vec | None = None) -> PETSc.Vec:
        """x = A⁻¹b on the one factorisation (into ``x`` if given); NumericalError if the solve fails."""
        x = x or self.A.createVecRight()
        self.ksp.solve(b, x)
        reason = self.ksp.getConvergedReason()
        if reason < 0:
            raise NumericalError(f"linear solve failed (KSP reason {reason})")
        return x

    def destroy(self):
        """Free the KSP and its factorisation."""
        self.ksp.destroy()
