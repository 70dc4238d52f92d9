"""The PETSc/SLEPc algebra layer of nomo: linear, constrained, nonlinear and eigen solves on Mats and Vecs.

It imports no DOLFINx, ufl, basix or ffcx, and no other module of :mod:`reference`: only :mod:`core`
and itself (``tests/test_architecture.py`` checks every import, inside functions too). The DOLFINx
side of reference builds the matrices; reduction uses this layer directly.

Modules (import them by name; nothing is imported here):

* ``options``            PETSc options database defaults for one solve (OptionsScope), SLEPc reasons by name
* ``direct``             DirectSolver: one MUMPS Cholesky/LU factorisation, many right-hand sides
* ``constrained``        K u = f with Cᵀu = 0 exactly (ConstrainedSystem), its inverse as a PC, 3-2-1 supports
* ``newton``             Newton's method on PETSc Vecs, with line searches
* ``time_schemes``       Newmark and generalised-α coefficients and step formulas (numpy or PETSc)
* ``symmetric_storage``  SBAIJ copies of symmetric AIJ matrices (faster products in the eigen solve)
* ``eigen``              EigenProblem / EigenSolver: every SLEPc eigen solve of nomo
* ``groups``             PETSc and SLEPc started on every rank before a job splits into groups of ranks
"""

__all__ = ["constrained", "direct", "eigen", "groups", "newton", "options", "symmetric_storage", "time_schemes"]
