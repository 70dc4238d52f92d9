"""Point constraints on selected inertial components (SphericalJoint(..., components=...), PointJoint).

A rod (tests/multibody/test_pendulum.py) whose end is held in x and z only
(free along y), under gravity −z, released at φ₀ = 0.8 from the vertical,
with a constant force F along y at its centre of mass. The reactions at
the end have no y component, so the centre of mass moves y = F t²/2m, and
the swing about the held point is the compound pendulum φ'' = −(3g/2ℓ) sin φ
(solve_ivp DOP853 rtol 1e-10).

Tolerances: the y motion is a constant acceleration, which the trapezoidal
rule integrates exactly, and it is linear and uncoupled from the swing (the
push acts at the centre of mass: no turning about x or z), so Newton's
first correction solves it to round-off every step; what is left is the
round-off of the recursion over the N steps, N·2ε·(y_max + hN ẏ_max), times
SAFETY (2e-11 m). The held components close to the Newton tolerance
(tests/multibody/bounds.py). The swing: (ωh)²/12 = 1.2e-6 per radian
(ω = 3.8 rad/s, h = 1e-3) over ωt = 5.8 rad of the 0.8 rad amplitude, 6e-6
rad; 5e-5 rad allows 9×.
"""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import InputError
from multibody import GeneralizedAlpha, MarkerLoad, PointJoint, SphericalJoint, System
from tests.multibody.bounds import newton_constraint_bound
from tests.multibody.test_pendulum import G, _ivp_single, angles, orientation, rod
from tests.tolerances import EPS, SAFETY, sum_bound


@pytest.mark.roundoff
def test_point_held_in_x_and_z_slides_freely_in_y():
    m, ell, phi0, F = 1.0, 1.0, 0.8, 0.7
    r = rod("rod", m, ell)
    sys = System([r], gravity=(0, 0, -G))
    joint = sys.add_joint(SphericalJoint("slot", sys.ground.marker("o"), r.marker("a"), components=("x", "z")))
    assert isinstance(joint, PointJoint) and isinstance(joint, SphericalJoint) and joint.n_equations == 2
    sys.add_force(MarkerLoad("push", r.marker("c", (ell / 2, 0, 0)), force=(0, F, 0)))
    sys.set_initial(r, orientation=orientation(phi0))
    end = r.marker("a")
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0, outputs={"end": lambda st: st.marker(end).position}).run(1.5)
    t = res.t
    N, h = len(t) - 1, 1e-3
    y_tol = SAFETY * N * 2 * EPS * (F * t[-1] ** 2 / (2 * m) + h * N * F * t[-1] / m)   # module docstring
    assert np.abs(res.body("rod")["r"][:, 1] - F * t ** 2 / (2 * m)).max() <= y_tol
    p = res.outputs["end"]
    assert np.abs(p[:, [0, 2]]).max() <= newton_constraint_bound(sys, res.x)      # held in x and z
    # and sliding along y: the end is the frame origin (marker a at (0, 0, 0)), r + A·0
    assert np.abs(p[:, 1] - F * t ** 2 / (2 * m)).max() <= y_tol
    assert np.abs(angles(res, "rod") - _ivp_single(phi0, ell, t)).max() < 5e-5
    assert len(res.lam[0]) == 2


@pytest.mark.roundoff
def test_component_combinations_are_separate_batches_and_full_is_spherical():
    """Two point joints of different shapes and a full spherical joint in one system: the batches group by
    class (fixed n_equations); a body held in (x, y, z) by components in another order is a ball joint."""
    r1, r2 = rod("r1", 1.0, 1.0), rod("r2", 1.0, 1.0)
    sys = System([r1, r2], gravity=(0, 0, -G))
    sys.set_initial(r2, position=(2.0, 0, 0))
    ball = sys.add_joint(SphericalJoint("ball", sys.ground.marker("o"), r1.marker("a")))
    assert type(ball) is SphericalJoint
    sys.add_joint(SphericalJoint("zxy", sys.ground.marker("o2", (2.0, 0, 0)), r2.marker("a"),
                                 components=("z", "x", "y")))
    sys.add_joint(SphericalJoint("y", r1.marker("b"), r2.marker("b"), components="y"))
    sys.assemble()
    shapes = sorted((type(bt.joints[0]).__name__, bt.ne) for bt in sys.batches)
    assert shapes == [("PointJoint_y", 1), ("PointJoint_zxy", 3), ("SphericalJoint", 3)]
    assert sys.n_c == 7
    g, G_ = sys.constraints(0.0, sys.x0)
    # as assembled the markers coincide (identity orientations): g is the round-off of r + A x_m (3-term
    # products of ≤ |r| + ℓ = 3 m), and an unclosed joint would show its metre-sized gap
    assert np.abs(g).max() <= 2 * sum_bound(4, 3.0) and G_.shape == (7, sys.n_w)


def test_point_joint_components_errors():
    r = rod("rod", 1.0, 1.0)
    o = System().ground.marker("o")
    for bad in ((), ("x", "x"), ("x", "w"), 3):
        with pytest.raises(InputError, match="components = "):
            SphericalJoint("j", o, r.marker("a"), components=bad)
