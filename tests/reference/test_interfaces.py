"""The interface operator B: Bᵀ of rigid motions returns them exactly; B of unit loads carries them."""
from __future__ import annotations

import numpy as np
import pytest

from reference.interfaces import interface, skew
from tests.reference.test_dolfinx_compat import box  # noqa: F401 - fixture
from reference import dolfinx_compat as dfx
from reference.elasticity import elastic_body


def _rigid(eb, t, theta, about):
    """Vec of u(x) = t + θ × (x − about) at the owned nodes."""
    X = eb.owned_node_coordinates()
    u = t + np.cross(theta, X - about)
    v = dfx.new_petsc_vec(eb.V)
    v.setArray(u.reshape(-1))
    return v


@pytest.mark.parametrize("degree", [1, 2])
def test_transpose_recovers_rigid_motion(box, degree):  # noqa: F811
    eb = elastic_body(box, degree=degree)
    iface = interface(eb, "x0")
    # Patch x = 0 of the 0.3 x 0.2 x 0.1 box: centroid (0, 0.1, 0.05), area 0.02.
    assert iface.area == pytest.approx(0.02, rel=1e-12)
    assert np.allclose(iface.centroid, [0.0, 0.1, 0.05], atol=1e-12)
    t, theta = np.array([1e-3, -2e-3, 3e-3]), np.array([4e-3, 5e-4, -6e-4])
    u = _rigid(eb, t, theta, iface.centroid)
    assert np.allclose(iface.motion(u), np.r_[t, theta], rtol=0, atol=1e-14)
    # At another reference point the translation moves rigidly: u_p = t + θ × (p − c).
    p = np.array([0.05, 0.1, 0.05])
    iface_p = interface(eb, "x0", point=p)
    assert np.allclose(iface_p.motion(u), np.r_[t + np.cross(theta, p - iface.centroid), theta], atol=1e-14)


def test_unit_loads_have_the_right_resultants(box):  # noqa: F811
    """Column k of B carries force/moment e_k about p: resultants from Bᵀ of rigid fields (duality)."""
    eb = elastic_body(box, degree=2)
    p = np.array([0.0, 0.0, 0.0])
    iface = interface(eb, "x0", point=p)
    for k in range(6):
        load = np.eye(6)[k]
        f = iface.load_vector(load)
        # Virtual work of f on a rigid motion (t, θ about p) = F·t + M·θ.
        for j in range(6):
            t, theta = np.eye(6)[j][:3], np.eye(6)[j][3:]
            w = f.dot(_rigid(eb, t, theta, p))
            assert w == pytest.approx(load[j], abs=1e-12)
    assert skew([1, 2, 3]) @ np.array([4, 5, 6]) == pytest.approx(np.cross([1, 2, 3], [4, 5, 6]))
