"""The interface operator B: Bᵀ of rigid motions returns them exactly; B of unit loads carries them."""
from __future__ import annotations

import numpy as np
import pytest

from reference import dolfinx_compat as dfx
from reference.components import skew
from reference.elasticity import elastic_body
from reference.interfaces import interface
from tests.reference.test_dolfinx_compat import LY, LZ, box  # noqa: F401 - fixture
from tests.tolerances import SAFETY, gamma, sum_bound


def _rigid_bounds(columns, eb, t, theta, about) -> np.ndarray:
    """Round-off bound of each c·u, u the rigid field t + θ × (x − about): SAFETY·γ_n Σ_i |c_i| ū_i.

    ū_i = |t| + |θ|·|x_i − about| is the size of the field's terms at node i: a component of the exact
    field may be much smaller (the normal rotation component on a flat face), but the coordinates'
    rounding and the columns' (J⁻¹, the facet quadrature) keep it at ε·ū_i, not 0. γ_n Σ_i |c_i| ū_i
    over the column's n nonzero DOFs is then the rigorous dot-product bound (Higham §3.1); SAFETY for
    the few operations inside each c_i.
    """
    X = eb.owned_node_coordinates()
    ubar = np.repeat(np.linalg.norm(t) + np.linalg.norm(theta) * np.linalg.norm(X - about, axis=1), 3)
    out = []
    for c in columns:
        ca = np.abs(c.getArray())
        out.append(SAFETY * sum_bound(max(int(np.count_nonzero(ca)), 1), float(ca @ ubar)))
    return np.array(out)


def _rigid(eb, t, theta, about):
    """Vec of u(x) = t + θ × (x − about) at the owned nodes."""
    X = eb.owned_node_coordinates()
    u = t + np.cross(theta, X - about)
    v = dfx.new_petsc_vec(eb.V)
    v.setArray(u.reshape(-1))
    return v


@pytest.mark.roundoff
@pytest.mark.parametrize("degree", [1, 2])
def test_transpose_recovers_rigid_motion(box, degree):  # noqa: F811
    eb = elastic_body(box, degree=degree)
    iface = interface(eb, "x0")
    # Patch x = 0 of the 0.3 x 0.2 x 0.1 box: centroid (0, 0.1, 0.05), area 0.02. Both are exact in exact
    # arithmetic for the flat patch (sums of facet integrals of polynomials); round-off: the area a sum of
    # n positive facet terms, each from a few operations: γ_{n+8}; the centroid ∫x dA / A, ≤ γ_{n+8}·max|x|
    # per component, twice (numerator, area), max|x| = |(0, 0.2, 0.1)|. A wrong facet set or quadrature
    # is O(1/n) off.
    n_facets = len(box.facet_tags.find(box.surfaces["x0"]))
    assert iface.area == pytest.approx(0.02, rel=gamma(n_facets + 8))
    x_max = float(np.hypot(LY, LZ))
    assert np.allclose(iface.centroid, [0.0, 0.1, 0.05], rtol=0, atol=2 * sum_bound(n_facets + 8, x_max))
    t, theta = np.array([1e-3, -2e-3, 3e-3]), np.array([4e-3, 5e-4, -6e-4])
    u = _rigid(eb, t, theta, iface.centroid)
    # Bᵀ returns a rigid field exactly in exact arithmetic (the fit is least squares over the discrete
    # field); round-off per row from its terms (_rigid_bounds): ~1e-15 to 1e-13, the rotation rows'
    # |c_i| being ~1/(A·r) larger. A fit that is not exact for rigid fields is O(|θ||r|) = 1e-4 off.
    assert np.all(np.abs(iface.motion(u) - np.r_[t, theta]) <= _rigid_bounds(iface.columns, eb, t, theta, iface.centroid))
    # At another reference point the translation moves rigidly: u_p = t + θ × (p − c).
    p = np.array([0.05, 0.1, 0.05])
    iface_p = interface(eb, "x0", point=p)
    expected = np.r_[t + np.cross(theta, p - iface.centroid), theta]
    # The same rows moved by (p − c) ×: ≤ γ₃ of |θ||p − c| more.
    slack = (_rigid_bounds(iface_p.columns, eb, t, theta, iface.centroid)
             + sum_bound(3, np.linalg.norm(theta) * np.linalg.norm(p - iface.centroid)))
    assert np.all(np.abs(iface_p.motion(u) - expected) <= slack)


@pytest.mark.roundoff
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
            # Exact in exact arithmetic; the dot's round-off from its terms (_rigid_bounds): ≤ 1e-12 for the
            # moment columns (|f_i| ~ 1/(A·r), lever arms |x − p| ≤ 0.22). A wrong column is O(1) off.
            assert w == pytest.approx(load[j], rel=0, abs=_rigid_bounds([f], eb, t, theta, p)[0])
    # Small integers: exact in floating point.
    assert np.array_equal(skew([1, 2, 3]) @ np.array([4, 5, 6]), np.cross([1, 2, 3], [4, 5, 6]))
