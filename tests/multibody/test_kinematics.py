"""Rotations, marker kinematics and joint Jacobians against independent references.

References: scipy.linalg.expm for the exponential map, explicit formulas for
quaternions, and central finite differences along x ∘ exp(s δw) for every
Jacobian (marker Jp, Jr; joint G). Tolerances: rounding for the closed forms;
the central differences have truncation error O(s²) ~ 1e-10 at s = 1e-5 and
rounding ~1e-16/s ~ 1e-11, so 1e-7 relative is a safe bound.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from multibody import (FixedJoint, InlineJoint, PinnedRevoluteJoint, PrismaticJoint, RevoluteJoint, SphericalJoint,
                       System, flexible_body)
from multibody.rotations import (cross, frame_with_axis, matrix_to_quaternion, quaternion_exp, quaternion_multiply,
                                 quaternion_to_matrix, rotation_and_tangent, rotation_vector_to_matrix, skew)
from tests.multibody.bodies import cantilever_data

RNG = np.random.default_rng(7)


def _unit_quaternions(n):
    p = RNG.normal(size=(n, 4))
    return p / np.linalg.norm(p, axis=1)[:, None]


def test_rotation_formulas():
    p = _unit_quaternions(6)
    for pk in p:
        e, p0 = pk[1:], pk[0]
        A = (2 * p0 ** 2 - 1) * np.eye(3) + 2 * (np.outer(e, e) + p0 * skew(e))
        assert np.abs(quaternion_to_matrix(pk) - A).max() < 1e-15
        assert np.abs(A.T @ A - np.eye(3)).max() < 1e-14
        assert np.abs(quaternion_to_matrix(matrix_to_quaternion(A)) - A).max() < 1e-14
    q = _unit_quaternions(6)
    assert np.abs(quaternion_to_matrix(quaternion_multiply(p, q))
                  - quaternion_to_matrix(p) @ quaternion_to_matrix(q)).max() < 1e-14
    a, b = RNG.normal(size=(5, 3)), RNG.normal(size=(5, 3))
    assert np.abs(cross(a, b) - np.cross(a, b)).max() < 1e-14
    assert np.abs((skew(a) @ b[:, :, None])[:, :, 0] - np.cross(a, b)).max() < 1e-14
    for axis in (0, 1, 2):
        F = frame_with_axis(RNG.normal(size=3), axis)
        assert np.abs(F.T @ F - np.eye(3)).max() < 1e-14 and np.linalg.det(F) > 0


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 0.3, 2.5])
def test_exponential_map_and_tangent(scale):
    """R(θ), its quaternion and the spatial tangent (Ṙ Rᵀ = skew(T θ̇)) against expm and a central difference,
    at angles on both sides of the series switch."""
    th = RNG.normal(size=(4, 3))
    th *= scale / np.linalg.norm(th, axis=1)[:, None]
    R, T = rotation_and_tangent(th)
    for k in range(4):
        E = scipy.linalg.expm(skew(th[k]))
        assert np.abs(R[k] - E).max() < 1e-14
        assert np.abs(rotation_vector_to_matrix(th[k]) - E).max() < 1e-14
        assert np.abs(quaternion_to_matrix(quaternion_exp(th[k])) - E).max() < 1e-14
        d = RNG.normal(size=3)
        s = 1e-6
        Rd = (scipy.linalg.expm(skew(th[k] + s * d)) - scipy.linalg.expm(skew(th[k] - s * d))) / (2 * s)
        W = Rd @ E.T
        assert np.abs(np.array([W[2, 1], W[0, 2], W[1, 0]]) - T[k] @ d).max() < 1e-8


def _flexible_pair():
    """Two deformed, rotated, moving lattice cantilevers (clamped-frame modes: U, Θ nonzero at the tip)."""
    data = cantilever_data(6)
    b1, b2 = flexible_body(data, "b1"), flexible_body(data, "b2")
    sys = System([b1, b2])
    for b in (b1, b2):
        sys.set_initial(b, position=RNG.normal(size=3), orientation=quaternion_to_matrix(_unit_quaternions(1)[0]),
                        q=0.05 * RNG.normal(size=6))
    return sys, b1, b2


def test_marker_jacobians_by_finite_differences():
    sys, b1, b2 = _flexible_pair()
    tip = b1.marker("tip")
    sys.add_output_marker(tip)
    sys.assemble()
    x = sys.x0
    dw = RNG.normal(size=sys.n_w)
    s = 1e-5
    from multibody.state import State

    st = State(sys, 0.0, x, dw)
    ms = st.marker(tip)
    plus, minus = State(sys, 0.0, sys.advance(x, s * dw), dw), State(sys, 0.0, sys.advance(x, -s * dw), dw)
    dp = (plus.marker(tip).position - minus.marker(tip).position) / (2 * s)
    assert np.abs(dp - ms.velocity).max() < 1e-7 * np.abs(dp).max()
    dQ = (plus.marker(tip).orientation - minus.marker(tip).orientation) / (2 * s)
    W = dQ @ ms.orientation.T
    omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
    assert np.abs(W + W.T).max() < 1e-7
    assert np.abs(omega - ms.angular_velocity).max() < 1e-7 * np.abs(omega).max()


@pytest.mark.parametrize("cls", [SphericalJoint, RevoluteJoint, FixedJoint, PrismaticJoint, InlineJoint,
                                 PinnedRevoluteJoint])
def test_joint_jacobians_by_finite_differences(cls):
    """G δw = d/ds g(x ∘ exp(s δw)) for each joint type between two deformed flexible bodies, with the joint
    frames defined at one configuration and evaluated at another (g ≠ 0, so every term of G counts)."""
    sys, b1, b2 = _flexible_pair()
    axis = RNG.normal(size=3) if cls.needs_axis else None
    sys.add_joint(cls("j", b1.marker("tip"), b2.marker("root"), axis=axis))
    sys.assemble()
    x = sys.advance(sys.x0, 0.1 * RNG.normal(size=sys.n_w))
    g, G = sys.constraints(0.0, x)
    assert G.shape == (cls.n_equations, sys.n_w)
    for _ in range(3):
        dw = RNG.normal(size=sys.n_w)
        s = 1e-5
        fd = (sys.constraints(0.0, sys.advance(x, s * dw), False)[0]
              - sys.constraints(0.0, sys.advance(x, -s * dw), False)[0]) / (2 * s)
        assert np.abs(fd - G @ dw).max() < 1e-7 * max(np.abs(fd).max(), 1.0), (fd, G @ dw)
