"""Hard case 3: linearly dependent frequency-response modes.

Difficulty: two interfaces on one patch (a joint and a force element on the same bracket) give
identical unit loads, so their frm are the same vectors; a load and its mirror image (−p) give
one frm twice, up to sign. Gram–Schmidt on such a set leaves a remainder at round-off level,
which kept would be noise normalised to a unit mode (and a spurious high ω̄).

Stable behaviour (reduction/orthogonalise.py): each dependent vector is dropped with its reason
(the M-norm left after projection, against the tolerance), none is kept twice: the set spans
exactly what the independent loads span — the same count and the same subspace as the frm of
one interface (principal angles of the two bases ~ round-off), M-orthonormal to 1e-10.

Body: the free steel bar 0.3 × 0.03 × 0.04 m, Q2 hexahedra of 30 mm (945 DOFs).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from reduction.eigenmodes import eigenmodes
from reduction.frm import frequency_response_modes
from reduction.orthogonalise import CHECK_TOL, DEPENDENCE_TOL, orthogonalise, orthonormality_errors
from reduction.unit_loads import unit_loads
from reference.components import LOAD_COMPONENTS
from reference.interfaces import interface
from tests.reduction.bodies import bar


@pytest.fixture(scope="module")
def body():
    b = bar(size=0.03, length=0.3, width=0.03, height=0.04)
    em = eigenmodes(b.K, b.M, 4, free=True, coords=b.coords, rigid=True)
    return b, em


def _frm(b, em, loads):
    f1 = float(em.of_kind("eigen").frequencies_hz[0])
    fr = frequency_response_modes(b.K, b.M, loads, free=True, first_hz=f1, coords=b.coords)
    return orthogonalise(em.concat(fr), b.K, b.M)


def _frm_basis(ms, M):
    V = np.array([v.getArray() for k, v in zip(ms.kinds, ms.vectors) if k == "frm"]).T
    return V


def test_two_interfaces_on_one_patch_keep_each_frm_once(body):
    b, em = body
    one = unit_loads({"tip": interface(b.eb, "tip", "end1")}, {"tip": LOAD_COMPONENTS})
    two = unit_loads({"tip": interface(b.eb, "tip", "end1"), "bracket": interface(b.eb, "bracket", "end1")},
                     {"tip": LOAD_COMPONENTS, "bracket": LOAD_COMPONENTS})
    ref, d_ref = _frm(b, em, one)
    ms, dropped = _frm(b, em, two)
    assert not d_ref
    assert len(dropped) == 6
    for d in dropped:
        assert d.generator.startswith("frm bracket.") and "linearly dependent" in d.reason
        # The remainder is the solves' round-off (two identical right-hand sides: ~1e-12 or less).
        assert d.value < DEPENDENCE_TOL
    assert sum(k == "frm" for k in ms.kinds) == sum(k == "frm" for k in ref.kinds) == 6
    m_err, k_err = orthonormality_errors(ms, b.K, b.M)
    assert m_err < CHECK_TOL and k_err < CHECK_TOL
    # The same subspace as one interface's frm: principal angles at round-off (1e-8 rad is wide for
    # vectors that agree to the 1e-12 of their solves) against O(1) for a different span.
    angles = scipy.linalg.subspace_angles(_frm_basis(ms, b.M), _frm_basis(ref, b.M))
    assert angles.max() < 1e-8


def test_a_load_and_its_mirror_give_one_frm(body):
    """p and −p (a symmetric pair of loads): the second is dropped as dependent, its reason recorded."""
    b, em = body
    (name, p), = unit_loads({"tip": interface(b.eb, "tip", "end1")}, {"tip": ("Fy",)})
    q = p.copy()
    q.scale(-1.0)
    ms, dropped = _frm(b, em, [(name, p), ("tip.-Fy", q)])
    assert [d.generator.split(" at ")[0] for d in dropped] == ["frm tip.-Fy"]
    assert "linearly dependent" in dropped[0].reason and f"{DEPENDENCE_TOL:.0e}" in dropped[0].reason
    assert sum(k == "frm" for k in ms.kinds) == 1
