"""Symmetric block storage for the eigen solve: the same operator, the same eigenpairs.

Body: the steel bar of tests/reduction/bodies.py (6,405 DOFs). Products of the SBAIJ copy equal
the AIJ matrix's to round-off: the same k <= 375 terms a row summed in another order, so each side
is within γ_k·(|A||x|)_i of the exact product and ‖Ax − Sx‖ <= 2γ_k‖A‖_∞‖x‖ (‖|A|‖₂ <= ‖A‖_∞ for
symmetric A) — a dropped triangle or block is off by ‖Ax‖ itself. The eigen solve on the copies
gives the AIJ solve's frequencies to the eigenvalues' round-off eig_bound(ω_max², ω²) (both
converge to tol 1e-10 in the residual, which enters the eigenvalues squared).
"""
from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from core.errors import InputError
from reduction.eigen import solve_eigen
from reduction.eigenmodes import rigid_body_modes
from reference.algebra.symmetric_storage import symmetric_combination, symmetric_copy
from tests.conftest import run_python
from tests.reduction.bodies import bar
from tests.reduction.scales import omega_max_sq, row_terms
from tests.tolerances import eig_bound, gamma


@pytest.fixture(scope="module")
def body():
    return bar()


@pytest.mark.roundoff
def test_products_equal_and_block_size_kept(body):
    for A in (body.K, body.M):
        S = symmetric_copy(A)
        assert S.getType().endswith("sbaij") and S.getBlockSize() == A.getBlockSize() == 3
        x = A.createVecRight()
        x.setRandom()
        y, z = A.createVecLeft(), A.createVecLeft()
        A.mult(x, y)
        S.mult(x, z)
        z.axpy(-1.0, y)
        bound = 2 * gamma(row_terms(A) + 1) * A.norm(PETSc.NormType.INFINITY) * x.norm()
        assert z.norm() <= bound, (z.norm() / bound, z.norm() / y.norm())
        S.destroy()


@pytest.mark.roundoff
def test_eigen_solve_same_frequencies_in_both_storages(body):
    rig = rigid_body_modes(body.M, body.coords, K=body.K)
    f = [solve_eigen(body.K, body.M, 6, deflation=rig.vectors, storage=s).frequencies_hz for s in ("aij", "sbaij")]
    print("aij vs sbaij:", np.abs(f[1] / f[0] - 1).max())
    # Each within eig_bound(ω_max², ω²) of the exact eigenvalue, a frequency half of it: ~1e-7 for the
    # lowest mode (ω_max²/ω₁² = 7e5); an SBAIJ copy that were not the same operator moves them by far more.
    w2 = (2 * np.pi * f[0]) ** 2
    bound = eig_bound(omega_max_sq(body.K, body.M), w2)
    assert np.all(np.abs(f[1] / f[0] - 1) <= bound), (np.abs(f[1] / f[0] - 1), bound)


def _diagonal(A: PETSc.Mat) -> PETSc.Mat:
    """A's diagonal as an AIJ matrix of A's layout: another nonzero pattern than A's."""
    D = PETSc.Mat().createAIJ(A.getSizes(), bsize=A.getBlockSize(), nnz=(1, 0), comm=A.getComm())
    D.setDiagonal(A.getDiagonal())
    D.assemble()
    assert len(D.getValuesCSR()[1]) == A.getLocalSize()[0] < len(A.getValuesCSR()[1])
    return D


@pytest.mark.roundoff
@pytest.mark.parametrize("pattern", ["same", "different"])
def test_combination_is_k_minus_sigma_m(body, pattern):
    """symmetric_combination(K, B, −σ) x = K x − σ B x: on the CSR arrays where B has K's pattern (M), through
    MatAXPY where it has not (M's diagonal). Each side sums the k ≤ row_terms + 1 terms of a row of
    |K| + |σ||B| in another order, so ‖Sx − (Kx − σBx)‖ ≤ 3γ_k (‖K‖_∞ + |σ|‖B‖_∞)‖x‖ (one more rounding for
    the combination of two products); a dropped triangle or a wrong sign of σ is off by ‖σBx‖ ≫ that."""
    inf = PETSc.NormType.INFINITY
    B = body.M if pattern == "same" else _diagonal(body.M)
    sigma = -body.K.norm(inf) / B.norm(inf)    # σB as large as K: either part missing shows
    S = symmetric_combination(body.K, B, -sigma)
    assert S.getType().endswith("sbaij") and S.getBlockSize() == 3
    x = body.K.createVecRight()
    x.setRandom()
    y, bx, z = body.K.createVecLeft(), body.K.createVecLeft(), body.K.createVecLeft()
    body.K.mult(x, y)
    B.mult(x, bx)
    y.axpy(-sigma, bx)
    S.mult(x, z)
    z.axpy(-1.0, y)
    bound = 3 * gamma(row_terms(body.K) + 1) * (body.K.norm(inf) + abs(sigma) * B.norm(inf)) * x.norm()
    assert z.norm() <= bound, (z.norm() / bound)
    assert bx.norm() * abs(sigma) > 1e6 * bound          # σB matters: the check could see it missing
    S.destroy()


def test_wrong_inputs_named(body):
    with pytest.raises(InputError, match="storage = 'dense'"):
        solve_eigen(body.K, body.M, 2, storage="dense")
    S = symmetric_copy(body.K)
    with pytest.raises(InputError, match="AIJ matrix"):
        symmetric_copy(S)
    with pytest.raises(InputError, match="AIJ matrix"):
        symmetric_combination(body.K, S, 1.0)


SNIPPET = """
from mpi4py import MPI
from petsc4py import PETSc
from reference.algebra.symmetric_storage import symmetric_copy
from tests.reduction.bodies import bar
from tests.reduction.scales import row_terms
from tests.tolerances import gamma
b = bar()
S = symmetric_copy(b.K)
x = b.K.createVecRight(); x.set(1.0); r0, r1 = x.getOwnershipRange()
x.setValues(range(r0, r1), [1.0 + 1e-3 * i for i in range(r0, r1)]); x.assemble()
y, z = b.K.createVecLeft(), b.K.createVecLeft()
b.K.mult(x, y); S.mult(x, z); z.axpy(-1.0, y)
err = z.norm() / (2 * gamma(row_terms(b.K) + 1) * b.K.norm(PETSc.NormType.INFINITY) * x.norm())
if MPI.COMM_WORLD.rank == 0:
    print("RESULT", err, S.getType())
"""


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="runs its own 2-rank job")
@pytest.mark.roundoff
def test_two_ranks_same_products():
    out = run_python(SNIPPET, ranks=2).stdout
    line = [s for s in out.splitlines() if s.startswith("RESULT")][-1].split()
    # RESULT: ‖Kx − Sx‖ over its round-off bound 2γ_k‖K‖_∞‖x‖ (module text; the ranks' parts of a row are
    # still k terms).
    assert line[2] == "mpisbaij" and float(line[1]) <= 1.0, line
