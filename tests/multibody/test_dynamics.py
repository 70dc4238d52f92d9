"""The floating-frame equations of motion against the brute-force kinetics of the particles they describe.

A lattice body is a set of point masses m_k; with the modes Φ its particle k
is at R_k = r + A (x_k + Φ_k q), so Ṙ_k = J_k w with J_k = [I, −A s̃_k, A Φ_k].
The independent reference, written here without the invariants:

    M = Σ m_k J_kᵀ J_k,     M ẇ + h = Σ m_k J_kᵀ (J_k ẇ + J̇_k w),     f_gravity = Σ m_k J_kᵀ g,

with J̇_k w a central difference of J_k(x ∘ exp(s w)) w. The clamped-frame
modes of the lattice cantilever have nonzero C_t, C_r, so every invariant
and every quadratic velocity term counts. Tolerances: M and f_gravity are
sums of the same products in another order (rounding, 1e-13 relative);
J̇ w has the difference's truncation error O(s²|w|³) ~ 1e-10 relative.
"""
from __future__ import annotations

import numpy as np
import pytest

from multibody import System, flexible_body
from multibody.rotations import quaternion_to_matrix, skew
from multibody.state import State
from tests.multibody.bodies import cantilever_data, cantilever_lattice

RNG = np.random.default_rng(3)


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
    assert np.abs(M[0] - M_ref).max() < 1e-13 * np.abs(M_ref).max()
    s = 1e-5
    Jp = _particle_jacobians(sys, sys.advance(x, s * w), lat.nodes, Phi)
    Jm = _particle_jacobians(sys, sys.advance(x, -s * w), lat.nodes, Phi)
    Jdw = np.einsum("kij,j->ki", (Jp - Jm) / (2 * s), w)
    f_ref = np.einsum("k,kji,kj->i", mk, J, np.einsum("kij,j->ki", J, wd) + Jdw)
    if gravity is not None:
        f_ref -= np.einsum("k,kji,j->i", mk, J, np.asarray(gravity))
    f_ref[6:] += body.inertia.modal_stiffness @ x[7:]
    err = np.abs(res - f_ref).max() / np.abs(f_ref).max()
    assert err < 1e-9, f"M ẇ + h + K q − f_g differs from the particle kinetics by {err:.3g} (relative)"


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
    R = x[0:3] + (A @ (lat.nodes + (Phi @ x[7:]).reshape(-1, 3)).T).T
    mk = lat.masses
    T = 0.5 * np.einsum("k,ki,ki->", mk, V, V)
    e = sys.energy(st)
    assert abs(e["kinetic"] - T) < 1e-13 * T
    assert abs(e["gravity"] + np.einsum("k,ki,i->", mk, R, g)) < 1e-12 * np.abs(mk @ R @ g).max()
    assert abs(e["elastic"] - 0.5 * x[7:] @ body.inertia.modal_stiffness @ x[7:]) < 1e-15
    P, L = sys.momentum(st)
    assert np.abs(P - mk @ V).max() < 1e-13 * np.abs(mk @ V).max()
    L_ref = np.einsum("k,ki->i", mk, np.cross(R, V))
    assert np.abs(L - L_ref).max() < 1e-12 * np.abs(L_ref).max()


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
    assert np.abs(Mf[:6, :6] - Mr).max() < 1e-14 * np.abs(Mr).max()
