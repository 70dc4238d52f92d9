"""The eigenproblem/eigensolver pair of reference.algebra.eigen on a problem with a closed-form answer.

The 1-D Laplacian A = tridiag(−1, 2, −1) of size N has the eigenvalues λ_k = 2 − 2 cos(kπ/(N+1)),
k = 1..N, with eigenvectors sin(jkπ/(N+1)); holding the first DOF (cᵀu = 0, c = e_1) leaves the same
matrix of size N − 1 on the other DOFs: λ_k = 2 − 2 cos(kπ/N). PETSc only, no DOLFINx.

Tolerances. A is symmetric, so for any unit vector x and number θ there is an eigenvalue within
‖A x − θ x‖ of θ (the residual bound; Parlett, *The Symmetric Eigenvalue Problem*, Thm 4.5.1): the
residual each test computes (SLEPc's relative error ‖Ax − λx‖/(|λ|‖x‖), or our own for the
constrained problem) bounds the solver's error. Round-off adds eig_bound(‖A‖, λ) (backward error ·
‖A‖/|λ|; ‖A‖₂ ≤ 4 by Gershgorin), which for the lowest λ is ε·κ(A) with κ = λ_N/λ_1 ≈ 4(N+1)²/π²:
the conditioning that a shift-and-invert at 0 solves with. The closed form itself is good to a few ε
absolute (cos to 1 ulp, one subtraction): sum_bound(2, 4) covers it. The gaps between neighbouring
λ_k (≥ 3π²/(N+1)² at the bottom, 1e-3 for N = 80) are orders above these bounds, so a pair matched to
the wrong k cannot pass.

Every test builds distributed matrices on MPI.COMM_WORLD (rows set by getOwnershipRange), so the
file also passes under ``mpirun -n 2`` (:func:`test_under_two_ranks` runs it so).
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from core.errors import ConvergenceError, InputError
from reference.algebra.constrained import ConstrainedInverse, ConstrainedSystem, unit_vectors
from reference.algebra.eigen import EigenConvergenceError, EigenProblem, EigenSolver
from tests.conftest import run_python
from tests.tolerances import eig_bound, sum_bound

pytestmark = pytest.mark.roundoff

N = 80
NORM_A = 4.0                     # ‖A‖₂ ≤ max row sum |−1| + |2| + |−1| (Gershgorin)
PREFIX = "test_algebra_eigen_"
# A direct factorisation that works on any number of ranks (SLEPc's default LU is serial only).
FACTOR = {"st_ksp_type": "preonly", "st_pc_type": "cholesky", "st_pc_factor_mat_solver_type": "mumps"}


def laplacian(n: int = N, comm=MPI.COMM_WORLD) -> PETSc.Mat:
    """tridiag(−1, 2, −1) of size n, rows distributed by PETSc."""
    A = PETSc.Mat().createAIJ([n, n], nnz=3, comm=comm)
    r0, r1 = A.getOwnershipRange()
    for i in range(r0, r1):
        cols = [j for j in (i - 1, i, i + 1) if 0 <= j < n]
        A.setValues([i], cols, [2.0 if j == i else -1.0 for j in cols])
    A.assemble()
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    return A


def identity(n: int = N, comm=MPI.COMM_WORLD) -> PETSc.Mat:
    """The n × n identity (the mass matrix B = I of the generalised problem)."""
    B = PETSc.Mat().createAIJ([n, n], nnz=1, comm=comm)
    r0, r1 = B.getOwnershipRange()
    for i in range(r0, r1):
        B.setValue(i, i, 1.0)
    B.assemble()
    return B


def exact(n: int) -> np.ndarray:
    """λ_k = 2 − 2 cos(kπ/(n+1)), k = 1..n, ascending."""
    return 2.0 - 2.0 * np.cos(np.arange(1, n + 1) * math.pi / (n + 1))


def check(values, residuals, expected):
    """Each computed λ within its residual bound, round-off and the closed form's own error of λ_k."""
    for lam, res, lam_k in zip(values, residuals, expected):
        bound = res * abs(lam) + eig_bound(NORM_A, lam_k) * lam_k + sum_bound(2, 4.0)
        assert abs(lam - lam_k) <= bound, (lam, lam_k, abs(lam - lam_k), bound)


def test_lowest_eigenvalues_by_shift_and_invert():
    """GHEP with B = I, the pairs nearest the target 0 (sinvert at 0): the four lowest λ_k."""
    A, B = laplacian(), identity()
    problem = EigenProblem(A, B, problem_type="GHEP", which="target_real", target=0.0, transform="sinvert")
    with EigenSolver(problem, 4, prefix=PREFIX, defaults={**FACTOR, "eps_tol": 1e-12}) as solver:
        sol = solver.solve(errors=True)
    assert sol.n_converged >= 4 and sol.tol == 1e-12
    pairs = sorted(sol.pairs, key=lambda p: p.value.real)[:4]
    values = [p.value.real for p in pairs]
    residuals = [p.error for p in pairs]
    # SLEPc's convergence estimate under sinvert is that of (A − σB)⁻¹B; the explicit residual of the
    # pencil is at most κ(A)·tol = 1e-8 relative (the conditioning of the solve): a sanity limit.
    assert max(residuals) <= 1e-6, residuals
    check(values, residuals, exact(N)[:4])
    # an eigenvector of λ_1 is ± sin(jπ/(N+1)): compare the normalised vectors
    x = pairs[0].vector
    r0, r1 = x.getOwnershipRange()
    s = x.duplicate()
    s.setValues(range(r0, r1), np.sin(np.arange(r0 + 1, r1 + 1) * math.pi / (N + 1)))
    s.assemble()
    cosine = abs(x.dot(s)) / (x.norm() * s.norm())
    # sin of the angle to the exact vector ≤ residual / gap (Davis–Kahan), the gap λ_2 − λ_1
    gap = exact(N)[1] - exact(N)[0]
    assert math.sqrt(max(0.0, 1.0 - cosine ** 2)) <= residuals[0] * values[0] / gap + 1e-7


def test_largest_magnitude_by_shift():
    """The standard problem (B = None), the largest |λ| with the plain 'shift' transform: λ_N, λ_N−1, λ_N−2."""
    A = laplacian()
    problem = EigenProblem(A, None, problem_type="HEP", which="largest_magnitude", shift=0.0, transform="shift")
    with EigenSolver(problem, 3, prefix=PREFIX, tol=1e-12, max_it=10000) as solver:
        sol = solver.solve(errors=True)
    pairs = sorted(sol.pairs, key=lambda p: -abs(p.value))[:3]
    assert all(abs(p.value.imag) == 0.0 for p in pairs)
    check([p.value.real for p in pairs], [p.error for p in pairs], exact(N)[::-1][:3])


def test_custom_constrained_inverse():
    """Shift-and-invert with a ConstrainedInverse as the ST's solve (matrix mode shell): u_1 = 0 held
    exactly, the eigenvalues of the Laplacian of size N − 1, λ_k = 2 − 2 cos(kπ/N)."""
    A, B = laplacian(), identity()
    c = unit_vectors(A.createVecRight(), [0])
    system = ConstrainedSystem(A, c, prefix=PREFIX + "constrained_")
    problem = EigenProblem(A, B, problem_type="GHEP", which="target_real", target=0.0, transform="sinvert",
                           inverse=ConstrainedInverse(system), mat_mode="shell")
    try:
        with EigenSolver(problem, 3, prefix=PREFIX, defaults={"eps_tol": 1e-12}) as solver:
            sol = solver.solve()
    finally:
        system.destroy()
    pairs = sorted(sol.pairs, key=lambda p: p.value.real)[:3]
    values, residuals = [], []
    for p in pairs:
        lam, x = p.value.real, p.vector
        # x ∈ ker cᵀ to round-off (the constrained solve's range); the residual on the free DOFs (the
        # reaction in row 1 taken out) is the residual of the (N−1)-matrix whose eigenvalue it is
        assert abs(c[0].dot(x)) <= 1e-12 * x.norm()
        r = A.createVecLeft()
        A.mult(x, r)
        r.axpy(-lam, x)
        r.axpy(-c[0].dot(r), c[0])
        values.append(lam)
        residuals.append(r.norm() / (abs(lam) * x.norm()))
    assert max(residuals) <= 1e-6, residuals
    check(values, residuals, exact(N - 1)[:3])


def test_non_convergence_names_the_reason():
    """max_it = 1 for ten pairs: EigenConvergenceError (a ConvergenceError) names DIVERGED_ITS, the counts, the fix."""
    A = laplacian()
    problem = EigenProblem(A, None, problem_type="HEP", which="largest_magnitude", transform="shift")
    with EigenSolver(problem, 10, prefix=PREFIX, tol=1e-14, max_it=1, what="test eigensolver",
                     hint="raise max_it") as solver:
        with pytest.raises(EigenConvergenceError, match=r"DIVERGED_ITS") as info:
            solver.solve()
    err = info.value
    assert isinstance(err, ConvergenceError)
    assert err.n_wanted == 10 and err.n_converged < 10 and err.iterations == 1
    assert err.reason.startswith("DIVERGED_ITS")
    msg = str(err)
    assert msg.startswith("test eigensolver did not converge: ") and f"{err.n_converged} of 10 pairs" in msg
    assert msg.endswith("; raise max_it")


def test_options_scope_leaves_the_database_as_found():
    """The defaults are in the database during the solve (the user's value wins) and gone after it, also on error."""
    opts = PETSc.Options()
    opts.setValue(PREFIX + "eps_tol", "1e-11")              # a user's PETSC_OPTIONS entry
    try:
        before = opts.getAll()
        A, B = laplacian(), identity()
        seen = []

        def progress(line):
            seen.append((opts.getString(PREFIX + "st_pc_type", None), opts.getString(PREFIX + "eps_tol", None)))
        problem = EigenProblem(A, B, problem_type="GHEP", which="target_real", target=0.0)
        with EigenSolver(problem, 2, prefix=PREFIX, defaults={**FACTOR, "eps_tol": 1e-12}, progress=progress) as s:
            sol = s.solve()
        assert seen and seen[0] == ("cholesky", "1e-11")       # defaults present; the user's tolerance kept
        assert sol.tol == 1e-11
        assert opts.getAll() == before
        failing = EigenProblem(A, None, problem_type="HEP", which="largest_magnitude", transform="shift")
        with EigenSolver(failing, 10, prefix=PREFIX, defaults={"eps_max_it": 1, "eps_ncv": 20}) as s:
            with pytest.raises(EigenConvergenceError, match="DIVERGED_ITS"):
                s.solve()
        assert opts.getAll() == before
    finally:
        opts.delValue(PREFIX + "eps_tol")


def test_wrong_settings_named():
    A = laplacian(4)
    with pytest.raises(InputError, match="which = 'lowest'"):
        EigenProblem(A, None, problem_type="HEP", which="lowest")
    with pytest.raises(InputError, match="needs a target"):
        EigenProblem(A, None, problem_type="HEP", which="target_real")
    with pytest.raises(InputError, match="needs B"):
        EigenProblem(A, None, problem_type="GHEP", which="largest_magnitude")
    with pytest.raises(InputError, match="transform = 'cayley'"):
        EigenProblem(A, None, problem_type="HEP", which="largest_magnitude", transform="cayley")
    with pytest.raises(InputError, match="n = 0"):
        EigenSolver(EigenProblem(A, None, problem_type="HEP", which="largest_magnitude"), 0, prefix=PREFIX)


@pytest.mark.mpi
def test_under_two_ranks():
    """This file's tests under mpirun -n 2 (matrices distributed over COMM_WORLD)."""
    if MPI.COMM_WORLD.size > 1:
        pytest.skip("already under mpirun")
    run_python("import sys, pytest; sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', '-m', 'not mpi', "
               f"{os.path.abspath(__file__)!r}]))", ranks=2)
