"""Hard case 1: a free-free body, whose stiffness matrix is singular (six rigid-body modes).

Difficulty: K has a six-dimensional null space. Eigen solves must find the rigid modes exactly
(or deflate them) and keep them apart from the first elastic mode; frequency-response and
inertia-relief modes need a factorisation that the null space does not break; a static solve
of a body that nothing holds has no solution and must say so, not return noise.

Stable behaviour checked: the analytic rigid modes lie in K's null space to round-off and the
deflated elastic modes satisfy the Buckens conditions RᵀMφ = 0; the first elastic frequency
equals the seventh eigenvalue of a second, undeflated solve (an independent code path); frm at
ω₁/2 and inertia-relief modes solve their defining equations; `nomo reference` of an
unsupported static case is an InputError naming [[supports]], and a support that leaves a
mechanism a NumericalError naming the mechanism.

Body: the free steel bar 0.3 × 0.03 × 0.04 m, Q2 hexahedra of 30 mm (945 DOFs).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from reduction.eigenmodes import eigenmodes
from reduction.frm import frequency_response_modes
from reduction.rigid_modes import null_space_residuals
from reduction.static_modes import inertia_relief_modes
from reduction.unit_loads import unit_loads
from reference.components import LOAD_COMPONENTS
from tests.conftest import run_nomo
from tests.reduction.bodies import bar
from tests.tolerances import BACKWARD, SAFETY


@pytest.fixture(scope="module")
def body():
    b = bar(size=0.03, length=0.3, width=0.03, height=0.04)
    return b, eigenmodes(b.K, b.M, 4, free=True, coords=b.coords, rigid=True)


def _dense(A) -> np.ndarray:
    n = A.getSize()[0]
    return A.getValues(range(n), range(n))


def _mult(A, x):
    y = A.createVecLeft()
    A.mult(x, y)
    return y


def _norm_inf(A) -> float:
    from petsc4py import PETSc

    return A.norm(PETSc.NormType.INFINITY)


def test_six_rigid_modes_are_separated_from_the_first_elastic_one(body):
    b, em = body
    rigid = em.of_kind("rigid")
    assert len(rigid) == 6
    # K r = 0 exactly for the analytic modes: what is left is the assembly's round-off, ε·‖K‖·(entries).
    assert null_space_residuals(b.K, list(rigid.vectors)).max() < 1e-10
    R = np.array([v.getArray() for v in rigid.vectors])
    mphi = b.M.createVecLeft()
    for v in em.of_kind("eigen").vectors:
        b.M.mult(v, mphi)
        # Buckens: imposed by projection, so round-off of one M-product (mass-normalised modes): 1e-12 is wide.
        assert np.abs(R @ mphi.getArray()).max() < 1e-12
    f_el = em.of_kind("eigen").frequencies_hz
    w1 = (2 * math.pi * f_el[0]) ** 2
    # The rigid modes' Rayleigh quotients are round-off: ‖K r‖ ≤ 1e-10 ‖K‖ for M-normalised r, far below ω₁².
    assert max(abs(r.dot(_mult(b.K, r))) for r in rigid.vectors) < 1e-6 * w1
    # A second method: LAPACK on the dense K, M (945 DOFs), no deflation: six round-off eigenvalues,
    # then ω₁². Both are backward stable (β·‖K‖ absolute); relative to ω₁² that is β·‖K‖/(ω₁²‖M‖)
    # ~ β·(ω_max/ω₁)² ≈ 1e-9 here; 1e-7 is wide and far below the 1e-3 of a wrong mode.
    lam = scipy.linalg.eigh(_dense(b.K), _dense(b.M), eigvals_only=True, subset_by_index=[0, 6])
    assert np.abs(lam[:6]).max() < 1e-6 * w1
    assert lam[6] == pytest.approx(w1, rel=1e-7)


def test_frm_and_inertia_relief_of_a_free_body_solve_their_equations(body):
    b, em = body
    loads = unit_loads({"end1": b.interfaces["end1"]}, {"end1": LOAD_COMPONENTS[:3]})
    f1 = float(em.of_kind("eigen").frequencies_hz[0])
    fr = frequency_response_modes(b.K, b.M, loads, free=True, first_hz=f1, coords=b.coords)
    assert fr.provenance["frm"]["negative_pivots"] == 6            # the six rigid modes below ω₀², Sylvester
    w2 = (2 * math.pi * f1 / 2) ** 2
    r = b.K.createVecLeft()
    m = b.M.createVecLeft()
    for (_, p), u in zip(loads, fr.vectors):
        b.K.mult(u, r)
        b.M.mult(u, m)
        r.axpy(-w2, m)
        r.axpy(-1.0, p)
        # A direct solve's residual: β·‖K − ω²M‖·‖u‖ (Higham), SAFETY for the block solve.
        assert r.norm() <= SAFETY * BACKWARD * _norm_inf(b.K) * u.norm()
    ir = inertia_relief_modes(b.K, b.M, loads, coords=b.coords)
    rigid = em.of_kind("rigid")
    for u in ir.vectors:
        b.M.mult(u, m)
        # RᵀMu = 0 is imposed by projection: round-off relative to ‖R‖‖Mu‖.
        assert np.abs(rigid.dot(m)).max() <= 1e-12 * m.norm() * math.sqrt(len(m.getArray()))


def test_static_solve_of_an_unsupported_body_is_a_clear_error(tmp_path):
    case = tmp_path / "free.toml"
    case.write_text("""title = "free"
[mesh]
builder = "bar"
params = { length = 0.3, width = 0.03, height = 0.04 }
size = 0.03
hex = true
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
[[loads]]
interface = "tip"
force = [0.0, 100.0, 0.0]
[analysis]
type = "linear_static"
""")
    proc = run_nomo(["reference", case, "-o", tmp_path / "r.h5"], check=False)
    assert proc.returncode == 2 and "no [[supports]]" in proc.stderr and "Traceback" not in proc.stderr
    # Held in x only at the root: five rigid motions left, a mechanism, named as such.
    case.write_text(case.read_text() + '[[supports]]\ninterface = "root"\ncomponents = ["ux"]\n')
    proc = run_nomo(["reference", case, "-o", tmp_path / "r.h5"], check=False)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "mechanism" in proc.stderr or "singular" in proc.stderr, proc.stderr
    assert not (tmp_path / "r.h5").exists()
