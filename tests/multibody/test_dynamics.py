"""The floating-frame equations of motion against the brute-force kinetics of the particles they describe.

A lattice body is a set of point masses m_k; with the modes Φ its particle k
is at R_k = r + A (x_k + Φ_k q), so Ṙ_k = J_k w with J_k = [I, −A s̃_k, A Φ_k].
The independent reference, written here without the invariants:

    M = Σ m_k J_kᵀ J_k,     M ẇ + h = Σ m_k J_kᵀ (J_k ẇ + J̇_k w),     f_gravity = Σ m_k J_kᵀ g,

with J̇_k w a central difference of J_k(x ∘ exp(s w)) w. The clamped-frame
modes of the lattice cantilever have nonzero C_t, C_r, so every invariant
and every quadratic velocity term counts.

Tolerances: the two routes are the same products m_k (·)(·) summed in
another order — over the N = 54 particles here, inside the invariants there,
which the equations then combine with q (≤ 1 + m + m² = 43 terms) and with A
(3-term products). Every term passes through fewer than 128 additions, so
each result is within γ_128·Σ|terms| of the exact one (tests/tolerances.py),
Σ|terms| the same sums taken of absolute values; the difference of the two
routes is within twice that. J̇ w adds the central difference's truncation
and round-off (tests/multibody/bounds.py). The bounds are
~1e-13 relative, while a missing or wrong invariant term (a q-dependent
inertia term is ~q² ~ 1e-3 of the inertia at q ~ 0.05) is orders above.
"""
from __future__ import annotations

import numpy as np
import pytest

from multibody import System, flexible_body
from multibody.rotations import quaternion_to_matrix, skew
from multibody.state import State
from tests.multibody.bodies import cantilever_data, cantilever_lattice
from tests.multibody.bounds import central_difference_bound
from tests.tolerances import sum_bound

pytestmark = pytest.mark.roundoff

RNG = np.random.default_rng(3)

#: The longest chain of additions a term goes through in either route (see the module docstring).
DEPTH = 128


def _particle_jacobians(sys, x, nodes, Phi):
    A = quaternion_to_matrix(x[3:7])
    q = x[7:]
    out = []
    for k in range(nodes.shape[0]):
        ph = Phi[3 * k:3 * k + 3]
        out.append(np.hstack([np.eye(3), -A @ skew(nodes[k] + ph @ q), A @ ph]))
    return np.array(out)


def _random_state(sys, m):
    x = np.zeros(sys.n_x)
    x[0:3] = RNG.normal(size=3)
    p = RNG.normal(size=4)
    x[3:7] = p / np.linalg.norm(p)
    x[7:] = 0.05 * RNG.normal(size=m)
    return x, RNG.normal(size=sys.n_w), RNG.normal(size=sys.n_w)


def _routes_bound(scale):
    """Both routes within γ_DEPTH·Σ|terms| of the exact value: their difference within twice that."""
    return 2 * sum_bound(DEPTH, scale)


@pytest.mark.parametrize("gravity", [None, (0.3, -1.0, -9.81)])
def test_equations_match_particle_kinetics(gravity):
    data = cantilever_data(6)
    lat = cantilever_lattice()
    Phi = data["/modes/shapes"]
    body = flexible_body(data, "b")
    assert np.abs(body.inertia.translational_coupling).max() > 0.1   # a frame with coupling
    sys = System([body], gravity=gravity)
    sys.assemble()
    x, w, wd = _random_state(sys, 6)
    res = np.zeros(sys.n_w)
    A, M = sys.groups[0].evaluate(x, w, wd, res)
    J = _particle_jacobians(sys, x, lat.nodes, Phi)
    mk = lat.masses
    M_ref = np.einsum("k,kji,kjl->il", mk, J, J)
    absJ = np.abs(J)
    M_abs = np.einsum("k,kji,kjl->il", mk, absJ, absJ)                # Σ_k m_k |J_k|ᵀ|J_k|
    assert np.all(np.abs(M[0] - M_ref) <= _routes_bound(M_abs))
    s = 1e-5

    def Jw_along(u):
        return np.einsum("kij,j->ki", _particle_jacobians(sys, sys.advance(x, u * w), lat.nodes, Phi), w)

    Jdw = (Jw_along(s) - Jw_along(-s)) / (2 * s)
    # J̇_k w: its error per component (J entries ≤ |s_k| + 1, times |w|), entering through Σ m_k |J_k|ᵀ
    fd = central_difference_bound(Jw_along, s, float(np.abs(absJ @ np.abs(w)).max()))
    inertial = np.einsum("kij,j->ki", J, wd) + Jdw
    f_ref = np.einsum("k,kji,kj->i", mk, J, inertial)
    f_abs = np.einsum("k,kji,kj->i", mk, absJ, np.einsum("kij,j->ki", absJ, np.abs(wd)) + np.abs(Jdw))
    if gravity is not None:
        g = np.asarray(gravity)
        f_ref -= np.einsum("k,kji,j->i", mk, J, g)
        f_abs += np.einsum("k,kji,j->i", mk, absJ, np.abs(g))
    # res carries K q as well: take out the same product (6 terms, |K||q| ~ 4e5 N: its round-off ~1e-10 N)
    K, q = body.inertia.modal_stiffness, x[7:]
    inertial_res = res.copy()
    inertial_res[6:] -= K @ q
    Kq_abs = np.zeros(sys.n_w)
    Kq_abs[6:] = np.abs(K) @ np.abs(q)
    tol = _routes_bound(f_abs) + fd * np.einsum("k,kji->i", mk, absJ).max() + 2 * sum_bound(6, Kq_abs)
    err = np.abs(inertial_res - f_ref)
    assert np.all(err <= tol), \
        f"M ẇ + h − f_g differs from the particle kinetics by {(err / tol).max():.3g} of its round-off bound"


def test_energy_and_momentum_match_particles():
    data = cantilever_data(6)
    lat = cantilever_lattice()
    Phi = data["/modes/shapes"]
    g = np.array([0.0, 0.0, -9.81])
    body = flexible_body(data, "b")
    sys = System([body], gravity=g)
    sys.assemble()
    x, w, _ = _random_state(sys, 6)
    st = State(sys, 0.0, x, w)
    J = _particle_jacobians(sys, x, lat.nodes, Phi)
    V = np.einsum("kij,j->ki", J, w)                           # particle velocities
    A = quaternion_to_matrix(x[3:7])
    s_k = lat.nodes + (Phi @ x[7:]).reshape(-1, 3)
    R = x[0:3] + (A @ s_k.T).T
    mk = lat.masses
    T = 0.5 * np.einsum("k,ki,ki->", mk, V, V)
    e = sys.energy(st)
    absJ = np.abs(J)
    V_abs = np.einsum("kij,j->ki", absJ, np.abs(w))            # the terms of each particle velocity
    R_abs = np.abs(x[0:3]) + (np.abs(A) @ np.abs(s_k).T).T      # the terms of each particle position
    assert abs(e["kinetic"] - T) <= _routes_bound(0.5 * np.einsum("k,ki,ki->", mk, V_abs, V_abs))
    assert abs(e["gravity"] + np.einsum("k,ki,i->", mk, R, g)) <= _routes_bound(mk @ R_abs @ np.abs(g))
    # ½ qᵀ K q both ways: 36-term sums of |q_i K_ij q_j| (~1e4 J: the round-off is ~1e-12 J)
    K, q = body.inertia.modal_stiffness, x[7:]
    assert abs(e["elastic"] - 0.5 * q @ K @ q) <= 2 * sum_bound(36, 0.5 * np.abs(q) @ np.abs(K) @ np.abs(q))
    P, L = sys.momentum(st)
    assert np.all(np.abs(P - mk @ V) <= _routes_bound(mk @ V_abs))
    L_ref = np.einsum("k,ki->i", mk, np.cross(R, V))
    # |(R × V)_i| ≤ |R||V| term by term (each component is two products of one R and one V component)
    RV = np.linalg.norm(R_abs, axis=1) * np.linalg.norm(V_abs, axis=1)
    assert np.abs(L - L_ref).max() <= _routes_bound(mk @ RV)


def test_rigid_body_is_the_zero_mode_case():
    """flexible=False: the file's mass, first moment and inertia, no modal coordinates, M = the rigid block."""
    data = cantilever_data(6)
    flex = flexible_body(data, "f")
    rigid = flexible_body(data, "r", flexible=False)
    assert rigid.n_modes == 0 and not rigid.flexible
    for sys_body in (flex, rigid):
        System([sys_body]).assemble()
    sf, sr = System([flex]), System([rigid])
    sf.assemble()
    sr.assemble()
    xf, wf, _ = _random_state(sf, 6)
    xr = xf[:7].copy()
    Mf = sf.mass_matrix(np.concatenate([xr, np.zeros(6)]))
    Mr = sr.mass_matrix(xr)
    # At q = 0 both evaluate the same m, S₀, I₀ with the same A, but through matmuls of other shapes (the modal
    # terms add exact zeros): the 3-term products A S̃ may round differently, by ≤ γ_3·|A||S̃| each.
    S_abs = np.abs(skew(flex.inertia.first_moment))
    A_abs = np.abs(quaternion_to_matrix(xr[3:7]))
    assert np.abs(Mf[:6, :6] - Mr).max() <= 2 * sum_bound(3, (A_abs @ S_abs).max())
