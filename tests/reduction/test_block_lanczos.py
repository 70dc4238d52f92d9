"""The block shift-and-invert Lanczos method (reference/algebra/block_lanczos.py) against SLEPc's Krylov–Schur.

Both solve the free steel bar (tests/reduction/bodies.py) for its 20 lowest elastic modes, the six
rigid modes deflated, on the same K and M at tol 1e-10. The two methods are independent (different
Krylov spaces, starts and stopping tests), so they agree to the accuracy of each: for a symmetric
pencil an eigenvalue's error is of the order of its residual squared times the condition of the
mode (Rayleigh quotient), here residuals ~1e-8 at most in the original pencil's relative measure,
so 1e-10 on λ leaves a factor 100 for the spread of the spectrum.
"""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import InputError
from reduction.eigen import pencil_residuals, solve_eigen
from reduction.eigenmodes import eigenmodes, rigid_body_modes
from tests.reduction.bodies import bar

N = 20
LAMBDA_AGREE = 1e-10
# The Buckens conditions RᵀMφ = 0 are imposed by projection after the solve (eigenmodes): round-off.
MEAN_AXIS = 1e-10


@pytest.fixture(scope="module")
def body():
    return bar(size=0.03)


def test_block_method_gives_slepcs_modes(body):
    slepc = eigenmodes(body.K, body.M, N, free=True, coords=body.coords, method="krylovschur")
    block = eigenmodes(body.K, body.M, N, free=True, coords=body.coords, method="block")
    lam_s, lam_b = (np.asarray(m.frequencies_hz) ** 2 for m in (slepc, block))
    assert np.abs(lam_b / lam_s - 1.0).max() < LAMBDA_AGREE, (lam_b / lam_s - 1.0)
    assert block.provenance["eigen"]["method"] == "block"
    rig = rigid_body_modes(body.M, body.coords)
    coupling = np.abs(np.array([[r.dot(mv) for r in rig.vectors] for mv in
                                (_times(body.M, v) for v in block.vectors)])).max()
    assert coupling < MEAN_AXIS
    # M-orthonormal, as SLEPc's
    G = block.project(body.M)
    assert np.abs(G - np.eye(N)).max() < 1e-10


def _times(A, v):
    y = A.createVecLeft()
    A.mult(v, y)
    return y


def test_pencil_residuals_are_the_one_by_one_residuals(body):
    """The block residual ‖Kx − λMx‖/(|λ|‖x‖) equals the one computed Vec by Vec. Random x and λ of the order of
    ‖K‖/‖M‖, so the residuals are O(1) and both computations agree to round-off, ~k ε (k ≤ 400 terms a row:
    1e-13); a column mixed up with another or λ applied to the wrong column is off by O(1)."""
    from petsc4py import PETSc

    inf = PETSc.NormType.INFINITY
    scale = body.K.norm(inf) / body.M.norm(inf)
    lam = scale * np.array([1e-3, 3e-2, 1.0])
    xs = []
    for i in range(3):
        x = body.K.createVecRight()
        x.setRandom()
        x.scale(1.0 + i)
        xs.append(x)
    r, mx = body.K.createVecLeft(), body.M.createVecLeft()
    expected = []
    for li, x in zip(lam, xs):
        body.K.mult(x, r)
        body.M.mult(x, mx)
        r.axpy(-li, mx)
        expected.append(r.norm() / (abs(li) * x.norm()))
    got = pencil_residuals(body.K, body.M, lam, xs)
    assert np.abs(got / np.array(expected) - 1.0).max() < 1e-12, (got, expected)
    assert np.ptp(expected) > 0.1 * max(expected)          # distinct residuals: a permutation would show


def test_block_method_needs_coordinates(body):
    with pytest.raises(InputError, match="coords"):
        solve_eigen(body.K, body.M, 4, method="block")


def test_free_bodies_solve_by_the_block_method_by_default(body):
    default = eigenmodes(body.K, body.M, 4, free=True, coords=body.coords)
    assert default.provenance["eigen"]["method"] == "block"
    rig = rigid_body_modes(body.M, body.coords)
    assert solve_eigen(body.K, body.M, 4, deflation=rig.vectors).method == "krylovschur"   # no coordinates: SLEPc


def test_block_method_for_one_mode(body):
    """Fewer wanted pairs than a block's columns: the basis still grows by whole blocks until converged."""
    slepc = eigenmodes(body.K, body.M, 1, free=True, coords=body.coords, method="krylovschur")
    block = eigenmodes(body.K, body.M, 1, free=True, coords=body.coords, method="block")
    assert abs(block.frequencies_hz[0] ** 2 / slepc.frequencies_hz[0] ** 2 - 1.0) < LAMBDA_AGREE


_SNIPPET = """
import json
from mpi4py import MPI
from reduction.eigenmodes import eigenmodes
from tests.reduction.bodies import bar
b = bar(size=0.03)
m = eigenmodes(b.K, b.M, 12, free=True, coords=b.coords, method="block")
if MPI.COMM_WORLD.rank == 0:
    print("FREQ", json.dumps([float(f) for f in m.frequencies_hz]))
"""


@pytest.mark.mpi
def test_block_method_two_ranks_give_the_serial_frequencies():
    """The start block is a function of the node coordinates, so 2 ranks solve the same problem from the same
    start: the frequencies agree to the solver's accuracy (LAMBDA_AGREE on λ, half of it on f)."""
    import json

    from tests.conftest import run_python

    runs = [json.loads(next(line for line in run_python(_SNIPPET, ranks=r).stdout.splitlines()
                            if line.startswith("FREQ"))[5:]) for r in (1, 2)]
    f1, f2 = (np.array(f) for f in runs)
    assert np.abs(f2 / f1 - 1.0).max() < 0.5 * LAMBDA_AGREE, np.abs(f2 / f1 - 1.0)
