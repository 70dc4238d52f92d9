"""The two-seat hinge: PinnedRevoluteJoint (point, 3 equations) at seat a + InlineJoint (2 equations) at seat b.

References: a rigid door on a vertical hinge axis under gravity (closed-form statics: the weight m g goes
axially into seat a, its moment about seat a as a radial couple m g c / h between the seats, c the
centre-of-mass offset from the axis, h the seat distance), and the same door with its axis horizontal
released as a compound pendulum, against a single RevoluteJoint (identical motion for a rigid body; the
revolute plus a spherical joint at seat b is redundant and is rejected).
"""
from __future__ import annotations

import numpy as np
import pytest

from meshes.errors import InputError
from multibody import (GeneralizedAlpha, InlineJoint, PinnedRevoluteJoint, RevoluteJoint, SphericalJoint, System,
                       rigid_body)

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


def test_statics_split_between_the_seats():
    s, door = _door()
    integ = GeneralizedAlpha(s, 1e-3, rho_inf=0.9)
    res = integ.run(0.05)
    st = integ.accepted_state()
    assert abs(st.joint_angle(s.joints[0])) < 1e-12
    r = s.joint_reactions(st)
    Fa, Fb = r["hinge"][2], r["hinge.pin"][2]             # forces on the door (side 2) at its seats
    mg = M * G
    np.testing.assert_allclose(Fa, [mg * C / H, 0.0, mg], atol=1e-8 * mg)
    np.testing.assert_allclose(Fb, [-mg * C / H, 0.0, 0.0], atol=1e-8 * mg)
    assert res.max_constraint < 1e-12


def test_pendulum_matches_the_single_revolute_and_redundancy_is_refused():
    horiz = dict(axis=(0.0, 1.0, 0.0), gravity=(0.0, 0.0, -G))
    angles = {}
    for two in (True, False):
        s, door = _door(**horiz, two_seats=two)
        j = s.joints[0]
        res = GeneralizedAlpha(s, 1e-3, rho_inf=0.9, outputs={"phi": lambda st, j=j: st.joint_angle(j)}).run(1.0)
        angles[two] = res.outputs["phi"]
        assert res.max_constraint < 1e-9
    assert np.abs(angles[True]).max() > 0.5                    # it swings
    np.testing.assert_allclose(angles[True], angles[False], atol=1e-9)
    s, _ = _door(**horiz, two_seats=False, redundant=True)
    with pytest.raises(InputError, match="rank deficient"):
        GeneralizedAlpha(s, 1e-3).run(0.01)
