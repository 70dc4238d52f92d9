"""The two-seat hinge: PinnedRevoluteJoint (point, 3 equations) at seat a + InlineJoint (2 equations) at seat b.

References: a rigid door on a vertical hinge axis under gravity (closed-form statics: the weight m g goes
axially into seat a, its moment about seat a as a radial couple m g c / h between the seats, c the
centre-of-mass offset from the axis, h the seat distance), and the same door with its axis horizontal
released as a compound pendulum, against a single RevoluteJoint (identical motion for a rigid body; the
revolute plus a spherical joint at seat b is redundant and is rejected).

Tolerances: the statics are exact in the discrete equations (a door at rest stays at rest: the
extrapolated ẇ = 0 is the solution, one Newton correction of round-off size per step), so the
reactions are those of one solve of the Newton matrix S = [[M, Gᵀ], [G, 0]]: κ(S)·(backward error)
of the solution (tests/tolerances.py). The swings of the two models are the same discrete equations
solved by Newton to its tolerance each step, so they differ by what the tolerance lets through
(tests/multibody/bounds.py), accumulated over the run.
"""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import InputError
from multibody import (
    GeneralizedAlpha,
    InlineJoint,
    PinnedRevoluteJoint,
    RevoluteJoint,
    SphericalJoint,
    System,
    rigid_body,
)
from multibody.integrator import generalized_alpha_parameters
from tests.multibody.bounds import newton_constraint_bound
from tests.tolerances import SAFETY, cond, solve_bound

M, C, H, G = 10.0, 0.5, 1.0, 9.81


def _door(axis=(0.0, 0.0, 1.0), gravity=(0.0, 0.0, -G), two_seats=True, redundant=False):
    s = System(gravity=gravity)
    a, b = np.zeros(3), H * np.asarray(axis, dtype=float)
    com = 0.5 * (a + b) + np.array([C, 0.0, 0.0])
    door = s.add_body(rigid_body("door", M, com, np.diag([0.8, 0.9, 0.2]), markers={"a": a, "b": b}))
    if two_seats:
        s.add_joint(PinnedRevoluteJoint("hinge", s.ground.marker("ga", a), door.marker("a"), axis=axis))
        s.add_joint(InlineJoint("hinge.pin", s.ground.marker("gb", b), door.marker("b"), axis=axis))
    else:
        s.add_joint(RevoluteJoint("hinge", s.ground.marker("ga", a), door.marker("a"), axis=axis))
        if redundant:
            s.add_joint(SphericalJoint("hinge_b", s.ground.marker("gb", b), door.marker("b")))
    return s, door


def _newton_matrix_condition(s):
    """κ of [[M, Gᵀ], [G, 0]] at the initial configuration (a rigid body: the Newton matrix itself)."""
    s.assemble()
    _, G_ = s.constraints(0.0, s.x0)
    nw, nc = s.n_w, s.n_c
    S = np.zeros((nw + nc, nw + nc))
    S[:nw, :nw] = s.mass_matrix(s.x0)
    S[:nw, nw:], S[nw:, :nw] = G_.T, G_
    return cond(S)


@pytest.mark.roundoff
def test_statics_split_between_the_seats():
    s, door = _door()
    kappa = _newton_matrix_condition(s)                    # 243
    integ = GeneralizedAlpha(s, 1e-3, rho_inf=0.9)
    t_end = 0.05
    res = integ.run(t_end)
    assert res.counters.newton_iterations == res.counters.steps   # at rest: one correction per step
    st = integ.accepted_state()
    mg = M * G
    # each step's ẇ (exactly 0) from a solve whose solution is λ ~ mg: |ẇ| ≤ κ·BACKWARD·mg, which over the
    # run turns the door by at most ½|ẇ|t² (6e-12 rad); a torque of 1 N·m about the axis would turn it 5e-4 rad
    assert abs(st.joint_angle(s.joints[0])) <= 0.5 * solve_bound(kappa, mg, safety=SAFETY) * t_end ** 2
    r = s.joint_reactions(st)
    Fa, Fb = r["hinge"][2], r["hinge.pin"][2]             # forces on the door (side 2) at its seats
    # λ from that solve: κ·BACKWARD relative (SAFETY for the reactions' own 6-term products and κ at x₀)
    tol = solve_bound(kappa, mg, safety=SAFETY)            # 5e-8 N against mg = 98 N
    np.testing.assert_allclose(Fa, [mg * C / H, 0.0, mg], rtol=0, atol=tol)
    np.testing.assert_allclose(Fb, [-mg * C / H, 0.0, 0.0], rtol=0, atol=tol)
    assert res.max_constraint <= newton_constraint_bound(s, res.x)


def test_pendulum_matches_the_single_revolute_and_redundancy_is_refused():
    """The same discrete equations in two joint sets: the swings differ by what Newton's tolerance lets
    through. Each step leaves the configuration within tol (1 rad scale) of its discrete value and the rate
    within γ/(βh)·tol (tests/multibody/bounds.py); a rate error δω moves the swing (ω = √(M g C/I) = 3.8 rad/s,
    I = 3.4 kg·m² about the axis) by δω/ω, so over N steps they part by at most N·tol·(1 + γ/(βhω)), SAFETY for
    the nonlinear swing's propagation. The runs use tol = 1e-13 (the iteration's round-off floor is ~1e-16)
    so that this bound, 5e-7 rad, stays far below the swing's 3 rad and any difference of the joints'
    kinematics."""
    horiz = dict(axis=(0.0, 1.0, 0.0), gravity=(0.0, 0.0, -G))
    h, t_end, tol, rho_inf = 1e-3, 1.0, 1e-13, 0.9
    angles = {}
    for two in (True, False):
        s, door = _door(**horiz, two_seats=two)
        j = s.joints[0]
        res = GeneralizedAlpha(s, h, rho_inf=rho_inf, tol=tol,
                               outputs={"phi": lambda st, j=j: st.joint_angle(j)}).run(t_end)
        angles[two] = res.outputs["phi"]
        assert res.max_constraint <= newton_constraint_bound(s, res.x, tol=tol)
    assert np.abs(angles[True]).max() > 0.5                    # it swings
    _, _, gamma, beta = generalized_alpha_parameters(rho_inf)
    omega = np.sqrt(M * G * C / (0.9 + M * C ** 2))
    N = round(t_end / h)
    np.testing.assert_allclose(angles[True], angles[False], rtol=0,
                               atol=SAFETY * N * tol * (1 + gamma / (beta * h * omega)))
    s, _ = _door(**horiz, two_seats=False, redundant=True)
    with pytest.raises(InputError, match="rank deficient"):
        GeneralizedAlpha(s, 1e-3).run(0.01)
