"""Joint motors (multibody.motors.JointMotor): a compound pendulum driven through a prescribed angle.

References: the prescribed profile itself (the constraint holds it to the
Newton tolerance) and the torque of the compound pendulum about its pivot,
τ = I_O φ̈_p + m g (ℓ/2) sin φ_p (I_O = mℓ²/3), evaluated on the profile.
Tolerances: the angle is enforced at position level (index 3), so it
follows φ_p to the Newton tolerance (1e-10 rad scaled). The multiplier is
an acceleration-level quantity: second order in h where the motion is
smooth (measured 8.8e-5 N·m at h = 1e-3, 2.2e-5 at h = 5e-4), but where
the smooth step starts and ends its jerk jumps (by 60·angle/duration³)
and generalised-α's accelerations overshoot by O(h): measured 0.025 N·m,
below I_O·(jerk jump)·h, decaying by the spurious root −ρ∞ per step
(ρ∞ = 0.5: 2⁻²⁰ after 20 steps), so the comparison leaves out 20 steps
after each.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from meshes.errors import InputError
from multibody import GeneralizedAlpha, JointMotor, RevoluteJoint, System
from tests.multibody.test_pendulum import angles, orientation, rod

G = 9.81


def _driven(phi0, start, profile, duration, angle, m=1.0, ell=1.0):
    r = rod("rod", m, ell)
    sys = System([r], gravity=(0, 0, -G))
    # axis −y: a growing joint angle swings the rod's tip from the downward vertical towards +x (φ grows)
    hinge = sys.add_joint(RevoluteJoint("pivot", sys.ground.marker("o"), r.marker("a"), axis=(0, -1, 0)))
    motor = sys.add_joint(JointMotor("drive", hinge, start, profile, duration, angle))
    sys.set_initial(r, orientation=orientation(phi0))
    return sys, hinge, motor


def test_motor_drives_a_pendulum_through_a_smooth_step():
    """Holds at φ₀ = 0.3 until 0.2 s, then turns 1.2 rad in 0.8 s (smooth step) and holds again: the joint
    angle follows φ_p to 1e-9 rad, the rod angle is φ₀ + joint angle, and the motor torque (−λ) equals
    I_O φ̈_p + m g ℓ/2 sin φ_p to 5e-4 N·m of its 5.5 N·m peak away from the profile's ends (see the module
    docstring), and is the hold torque m g ℓ/2 sin φ₀ before the start."""
    m, ell, phi0, start, dur, ang = 1.0, 1.0, 0.3, 0.2, 0.8, 1.2
    sys, hinge, motor = _driven(phi0, start, "smooth_step", dur, ang, m, ell)
    h = 1e-3
    res = GeneralizedAlpha(sys, h, rho_inf=0.5, outputs={"phi": lambda st: st.joint_angle(hinge),
                                                         "tau": lambda st: motor.torque(st)}).run(1.3)
    t = res.t
    prof = np.array([motor.profile_angle(s) for s in t])
    assert np.abs(res.outputs["phi"] - prof).max() < 1e-9
    assert np.abs(angles(res, "rod") - (phi0 + prof)).max() < 1e-9
    assert motor.profile_angle(start) == 0.0 and motor.profile_angle(start + dur) == ang
    acc = np.array([motor.profile_acceleration(s) for s in t])
    I_O = m * ell ** 2 / 3
    tau_ref = I_O * acc + m * G * ell / 2 * np.sin(phi0 + prof)
    err = np.abs(res.outputs["tau"] - tau_ref)
    kink = ((t > start) & (t < start + 20 * h)) | ((t > start + dur) & (t < start + dur + 20 * h))
    assert err[~kink].max() < 5e-4, f"torque error {err[~kink].max():.3g} N·m (peak {np.abs(tau_ref).max():.3g})"
    jerk_jump = 60 * ang / dur ** 3
    assert err[kink].max() < I_O * jerk_jump * h, f"overshoot {err[kink].max():.3g} N·m"
    hold = t < start
    assert np.abs(res.outputs["tau"][hold] - m * G * ell / 2 * math.sin(phi0)).max() < 1e-6
    assert np.abs(res.body("rod")["omega"][hold]).max() < 1e-9             # before start the joint holds
    assert np.abs(res.outputs["phi"][t > start + dur]  - ang).max() < 1e-9    # and after the move
    assert len(res.lam[0]) == 6                                            # 5 hinge rows + 1 motor row
    # the motor's reaction is a pure moment about the axis on the rod (side 2)
    reac = sys.joint_reactions(res_state(res, sys))
    F1, M1, F2, M2 = reac["drive"]
    assert np.abs(F2).max() == 0.0 and np.allclose(M2, res.outputs["tau"][-1] * np.array([0, -1.0, 0]), atol=1e-12)


def res_state(res, sys):
    from multibody import State
    return State(sys, res.t[-1], res.x[-1], res.w[-1], lam=res.lam[-1])


def test_ramp_profile_and_unwrapping_past_pi():
    """A ramp of 4 rad in 1 s (past π: the angle is unwrapped) on a pendulum without gravity: the joint
    angle is the ramp (t − start)·4 rad/s to 1e-9 rad."""
    sys, hinge, motor = _driven(0.0, 0.1, "ramp", 1.0, 4.0)
    sys.gravity = None
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, outputs={"phi": lambda st: st.joint_angle(hinge)}).run(1.3)
    ref = np.clip((res.t - 0.1) * 4.0, 0.0, 4.0)
    assert res.outputs["phi"].max() > math.pi
    assert np.abs(res.outputs["phi"] - ref).max() < 1e-9
    assert motor.profile_rate(0.5) == pytest.approx(4.0)


def test_motor_input_errors():
    sys, hinge, _ = _driven(0.0, 0.0, "smooth_step", 1.0, 1.0)
    with pytest.raises(InputError, match="profile = 'cubic'.*smooth_step, ramp"):
        JointMotor("m", hinge, 0.0, "cubic", 1.0, 1.0)
    with pytest.raises(InputError, match="duration = 0"):
        JointMotor("m", hinge, 0.0, "ramp", 0.0, 1.0)
    with pytest.raises(InputError, match="start = -1"):
        JointMotor("m", hinge, -1.0, "ramp", 1.0, 1.0)
    with pytest.raises(InputError, match="needs|drives a revolute"):
        from multibody import SphericalJoint
        JointMotor("m", SphericalJoint("s", hinge.marker1, hinge.marker2), 0.0, "ramp", 1.0, 1.0)
