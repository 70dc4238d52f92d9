"""Rotations, marker kinematics and joint Jacobians against independent references.

References: scipy.linalg.expm for the exponential map, explicit formulas for
quaternions, and central finite differences along x ∘ exp(s δw) for every
Jacobian (marker Jp, Jr; joint G).

Tolerances. The closed forms are exact in exact arithmetic: their bounds are
the round-off of the few short sums that build them (tests/tolerances.py,
γ_n·Σ|terms|), and a wrong formula or coefficient would differ by O(1) (a
wrong series term at the switch by ≥ 1e-9): many decades above. A central
difference D_s f = (f(s) − f(−s))/2s differs from f'(0) by its truncation
s²/6·|f'''| plus the round-off of the two evaluations divided by 2s
(tests/multibody/bounds.py); at s = 1e-5 on metre- and radian-sized
quantities that is ~1e-9, while a wrong or missing Jacobian term is of the
size of the Jacobian itself (O(1) relative).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from multibody import (
    FixedJoint,
    InlineJoint,
    PinnedRevoluteJoint,
    PrismaticJoint,
    RevoluteJoint,
    SphericalJoint,
    System,
    flexible_body,
)
from multibody.rotations import (
    cross,
    frame_with_axis,
    matrix_to_quaternion,
    quaternion_exp,
    quaternion_multiply,
    quaternion_to_matrix,
    rotation_and_tangent,
    rotation_vector_to_matrix,
    skew,
)
from tests.multibody.bodies import cantilever_data
from tests.multibody.bounds import central_difference_bound
from tests.tolerances import SAFETY, sum_bound

RNG = np.random.default_rng(7)

#: Round-off of one entry of A(p) for a unit quaternion p: quaternion_to_matrix sums the 16 products p_i p_j
#: with the table's coefficients (Σ|terms| ≤ p₀² + |e|² + 2p_i² ≤ 3 on the diagonal, ≤ 2 off it), and the
#: explicit formula (2p₀² − 1) δ_ij + 2(e_i e_j + p₀ skew(e)_ij) has fewer terms of the same sizes; the
#: normalisation |p| = 1 (to γ_4 + ε) changes an entry by less than that.
ROT = sum_bound(16, 3.0)


def _unit_quaternions(n):
    p = RNG.normal(size=(n, 4))
    return p / np.linalg.norm(p, axis=1)[:, None]


@pytest.mark.roundoff
def test_rotation_formulas():
    p = _unit_quaternions(6)
    for pk in p:
        e, p0 = pk[1:], pk[0]
        A = (2 * p0 ** 2 - 1) * np.eye(3) + 2 * (np.outer(e, e) + p0 * skew(e))
        # two evaluations of the same entries, each within ROT of the exact A(p)
        assert np.abs(quaternion_to_matrix(pk) - A).max() <= 2 * ROT
        # (AᵀA)_ij = Σ_k A_ki A_kj: the entry errors enter with weight Σ_k (|A_ki| + |A_kj|) ≤ 2√3, plus the
        # 3-term product itself (Σ|A_ki A_kj| ≤ 1)
        assert np.abs(A.T @ A - np.eye(3)).max() <= 2 * np.sqrt(3) * ROT + sum_bound(3, 1.0)
        # Shepperd's method divides by its largest component (≥ 1/2), so p is within ~ROT of the exact one; A(p)
        # has slope ≤ 6 in p and its own ROT, and the computed A is ROT from the rotation p represents: 8 ROT
        assert np.abs(quaternion_to_matrix(matrix_to_quaternion(A)) - A).max() <= 8 * ROT
    q = _unit_quaternions(6)
    # p ⊗ q: 16-term sums with Σ|terms| ≤ |p||q| = 1, so |p ⊗ q| = 1 to 2γ_16 and A(p ⊗ q) within 2 ROT; the
    # product A(p) A(q) carries 2√3 ROT + γ_3 (as for AᵀA above): 6 ROT covers both
    assert np.abs(quaternion_to_matrix(quaternion_multiply(p, q))
                  - quaternion_to_matrix(p) @ quaternion_to_matrix(q)).max() <= 6 * ROT
    a, b = RNG.normal(size=(5, 3)), RNG.normal(size=(5, 3))
    ab = float(np.max(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)))   # |a_i b_j| + |a_j b_i| ≤ |a||b|
    # cross: a 9-term table sum; np.cross: a 2-term difference
    assert np.abs(cross(a, b) - np.cross(a, b)).max() <= sum_bound(9, ab) + sum_bound(2, ab)
    # skew(a) (exact: one nonzero term per entry) times b: a 3-term sum
    assert np.abs((skew(a) @ b[:, :, None])[:, :, 0] - np.cross(a, b)).max() <= sum_bound(3, ab) + sum_bound(2, ab)
    for axis in (0, 1, 2):
        F = frame_with_axis(RNG.normal(size=3), axis)
        # columns from normalisations and 9-term cross products of unit vectors: each entry within γ_9 + 2ε of
        # an orthonormal frame, entering FᵀF with weight 2√3 as above
        assert np.abs(F.T @ F - np.eye(3)).max() <= 2 * np.sqrt(3) * sum_bound(12, 1.0) + sum_bound(3, 1.0)
        assert np.linalg.det(F) > 0


def _rodrigues_bound(a: float) -> float:
    """Round-off of an entry of R(θ), |θ| = a, from Rodrigues' formula or scipy's expm.

    I + c₁ θ̃ + c₂ θ̃² are 3-term sums whose terms are at most 1, a and a² (c₁ ≤ 1, c₂ ≤ ½, θ̃² a 3-term product
    of entries ≤ a; the cancellation in 1 − cos a costs an absolute ε on c₂a²). expm (Al-Mohy & Higham) is
    backward stable and exp is well conditioned on a skew matrix (condition ≤ 1 + a): SAFETY covers it.
    """
    return SAFETY * sum_bound(3, 1.0 + a + a * a)


@pytest.mark.roundoff
@pytest.mark.parametrize("scale", [1e-6, 1e-3, 0.3, 2.5])
def test_exponential_map_and_tangent(scale):
    """R(θ), its quaternion and the spatial tangent (Ṙ Rᵀ = skew(T θ̇)) against expm and a central difference,
    at angles on both sides of the series switch."""
    th = RNG.normal(size=(4, 3))
    th *= scale / np.linalg.norm(th, axis=1)[:, None]
    R, T = rotation_and_tangent(th)
    tol = 2 * _rodrigues_bound(scale)              # two evaluations, each within _rodrigues_bound of exp(θ̃)
    for k in range(4):
        E = scipy.linalg.expm(skew(th[k]))
        assert np.abs(R[k] - E).max() <= tol
        assert np.abs(rotation_vector_to_matrix(th[k]) - E).max() <= tol
        # the quaternion (cos a/2, sin(a/2) θ/a) to ~2ε, then A(p): ROT
        assert np.abs(quaternion_to_matrix(quaternion_exp(th[k])) - E).max() <= ROT + _rodrigues_bound(scale)
        d = RNG.normal(size=3)
        s = 1e-6

        def skew_part(u):
            W = scipy.linalg.expm(skew(th[k] + u * d)) @ E.T
            return np.array([W[2, 1], W[0, 2], W[1, 0]])

        W = (scipy.linalg.expm(skew(th[k] + s * d)) - scipy.linalg.expm(skew(th[k] - s * d))) / (2 * s) @ E.T
        # the difference of two expm results (each within _rodrigues_bound) over 2s, times Eᵀ (3-term rows of a
        # rotation: ×√3), plus the truncation s²/6·|f'''|: ~1e-8 at most, while a wrong tangent coefficient
        # changes T d by c₂a|d| ≥ 5e-7 even at a = 1e-6
        fd_tol = central_difference_bound(skew_part, s, 0.0) + np.sqrt(3) * _rodrigues_bound(scale) / s
        assert np.abs(np.array([W[2, 1], W[0, 2], W[1, 0]]) - T[k] @ d).max() <= fd_tol


def _flexible_pair():
    """Two deformed, rotated, moving lattice cantilevers (clamped-frame modes: U, Θ nonzero at the tip)."""
    data = cantilever_data(6)
    b1, b2 = flexible_body(data, "b1"), flexible_body(data, "b2")
    sys = System([b1, b2])
    for b in (b1, b2):
        sys.set_initial(b, position=RNG.normal(size=3), orientation=quaternion_to_matrix(_unit_quaternions(1)[0]),
                        q=0.05 * RNG.normal(size=6))
    return sys, b1, b2


def _position_scale(sys, x):
    """The size of the terms of a marker position r + A(x + Φq): the largest |r| plus the body size."""
    return max(float(np.abs(x[sl][0:3]).max()) for sl in (sys.body_slices(b)[0] for b in sys.bodies)) \
        + sys.length_scale


@pytest.mark.roundoff
def test_marker_jacobians_by_finite_differences():
    sys, b1, b2 = _flexible_pair()
    tip = b1.marker("tip")
    sys.add_output_marker(tip)
    sys.assemble()
    x = sys.x0
    dw = RNG.normal(size=sys.n_w)
    s = 1e-5
    from multibody.state import State

    def at(u):
        return State(sys, 0.0, sys.advance(x, u * dw), dw).marker(tip)

    st = State(sys, 0.0, x, dw)
    ms = st.marker(tip)
    plus, minus = at(s), at(-s)
    dp = (plus.position - minus.position) / (2 * s)
    # positions: terms up to |r| + body size; the bound is ~1e-9 m/s against velocities of ~1 m/s
    tol = central_difference_bound(lambda u: at(u).position, s, _position_scale(sys, x))
    assert np.abs(dp - ms.velocity).max() <= tol
    dQ = (plus.orientation - minus.orientation) / (2 * s)
    W = dQ @ ms.orientation.T
    omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
    # orientations: entries ≤ 1; W = dQ Qᵀ sums 3 such differences (×√3)
    tol = np.sqrt(3) * central_difference_bound(lambda u: at(u).orientation, s, 1.0)
    assert np.abs(W + W.T).max() <= 2 * tol
    assert np.abs(omega - ms.angular_velocity).max() <= tol


@pytest.mark.roundoff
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
    # rows: position differences (terms up to |r| + body size) and dot products of unit vectors (≤ 1)
    scale = _position_scale(sys, x)
    for _ in range(3):
        dw = RNG.normal(size=sys.n_w)
        s = 1e-5

        def g_along(u, dw=dw):
            return sys.constraints(0.0, sys.advance(x, u * dw), False)[0]

        fd = (g_along(s) - g_along(-s)) / (2 * s)
        tol = central_difference_bound(g_along, s, scale)
        assert np.abs(fd - G @ dw).max() <= tol, (fd, G @ dw, tol)
