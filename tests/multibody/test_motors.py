"""Joint motors (multibody.motors.JointMotor): a compound pendulum driven through a prescribed angle.

References: the prescribed profile itself (the constraint holds it to the
Newton tolerance) and the torque of the compound pendulum about its pivot,
τ = I_O φ̈_p + m g (ℓ/2) sin φ_p (I_O = mℓ²/3), evaluated on the profile.
Tolerances: the angle is enforced at position level (index 3), so it
follows φ_p to the Newton tolerance (tests/multibody/bounds.py:
tol·Σ_j |G_ij| s_j, 1e-10 rad here); a velocity carries that tolerance times
c_w/c_x = γ/(βh), the multiplier (an acceleration-level quantity) the
tolerance over c_x times the inertia. The multiplier is also second order
in h where the motion is smooth: generalised-α's ẇ errs by C h² d⁴φ_p/dt⁴
with C = O(1), and d⁴φ_p/dt⁴ of the smooth step 10u³ − 15u⁴ + 6u⁵ is at
most 360·angle/duration⁴ = 1.05e3 rad/s⁴, so I_O h² max|d⁴φ_p/dt⁴| =
3.5e-4 N·m at h = 1e-3 (measured 8.8e-5, C ≈ 0.25, and a quarter of it at
h = 5e-4), plus at most I_O·tol/c_x = 1.1e-4 N·m from the Newton
tolerance: the bound 5e-4 N·m holds for C ≤ 1. Where the step starts and
ends its jerk jumps (by 60·angle/duration³) and generalised-α's
accelerations overshoot by O(h): below I_O·(jerk jump)·h, decaying by the
spurious root −ρ∞ per step (ρ∞ = 0.5: 2⁻²⁰ after 20 steps), so the smooth
comparison leaves out 20 steps after each.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.errors import InputError
from multibody import GeneralizedAlpha, JointMotor, RevoluteJoint, System
from tests.multibody.bounds import newton_acceleration_bound, newton_constraint_bound, newton_velocity_bound
from tests.multibody.test_pendulum import angles, orientation, rod
from tests.tolerances import EPS, sum_bound

G = 9.81


def _driven(phi0, start, profile, duration, angle, m=1.0, ell=1.0):
    r = rod("rod", m, ell)
    sys = System([r], gravity=(0, 0, -G))
    # axis −y: a growing joint angle swings the rod's tip from the downward vertical towards +x (φ grows)
    hinge = sys.add_joint(RevoluteJoint("pivot", sys.ground.marker("o"), r.marker("a"), axis=(0, -1, 0)))
    motor = sys.add_joint(JointMotor("drive", hinge, start, profile, duration, angle))
    sys.set_initial(r, orientation=orientation(phi0))
    return sys, hinge, motor


@pytest.mark.roundoff
def test_motor_drives_a_pendulum_through_a_smooth_step():
    """Holds at φ₀ = 0.3 until 0.2 s, then turns 1.2 rad in 0.8 s (smooth step) and holds again: the joint
    angle follows φ_p to the Newton tolerance, the rod angle is φ₀ + joint angle, and the motor torque (−λ)
    equals I_O φ̈_p + m g ℓ/2 sin φ_p to 5e-4 N·m of its 5.5 N·m peak away from the profile's ends (see the
    module docstring), and is the hold torque m g ℓ/2 sin φ₀ before the start."""
    m, ell, phi0, start, dur, ang = 1.0, 1.0, 0.3, 0.2, 0.8, 1.2
    sys, hinge, motor = _driven(phi0, start, "smooth_step", dur, ang, m, ell)
    h = 1e-3
    res = GeneralizedAlpha(sys, h, rho_inf=0.5, outputs={"phi": lambda st: st.joint_angle(hinge),
                                                         "tau": lambda st: motor.torque(st)}).run(1.3)
    t = res.t
    prof = np.array([motor.profile_angle(s) for s in t])
    g_tol = newton_constraint_bound(sys, res.x)                      # the motor row (and the hinge's)
    assert np.abs(res.outputs["phi"] - prof).max() <= g_tol
    assert np.abs(angles(res, "rod") - (phi0 + prof)).max() <= g_tol + sum_bound(4, phi0 + ang)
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
    # static: the multiplier to the Newton tolerance's ẇ (tol/c_x, 3.4e-4 rad/s² at ρ∞ = 0.5) times I_O:
    # 1e-4 N·m against the 1.45 N·m hold torque
    assert np.abs(res.outputs["tau"][hold] - m * G * ell / 2 * math.sin(phi0)).max() <= \
        I_O * newton_acceleration_bound(h, 0.5)
    # before start the joint holds, after the move too (Newton's velocity and constraint bounds)
    assert np.abs(res.body("rod")["omega"][hold]).max() <= newton_velocity_bound(h, 0.5)
    assert np.abs(res.outputs["phi"][t > start + dur] - ang).max() <= g_tol
    assert len(res.lam[0]) == 6                                            # 5 hinge rows + 1 motor row
    # the motor's reaction is a pure moment about the axis on the rod (side 2)
    reac = sys.joint_reactions(res_state(res, sys))
    F1, M1, F2, M2 = reac["drive"]
    # −c₂ᵀλ with c₂ = (0, z₁) (an exact zero force; z₁ a unit vector built to γ_6)
    tau = res.outputs["tau"][-1]
    assert np.abs(F2).max() == 0.0
    assert np.allclose(M2, tau * np.array([0, -1.0, 0]), rtol=0, atol=sum_bound(6, abs(tau)))


def res_state(res, sys):
    from multibody import State
    return State(sys, res.t[-1], res.x[-1], res.w[-1], lam=res.lam[-1])


@pytest.mark.roundoff
def test_ramp_profile_and_unwrapping_past_pi():
    """A ramp of 4 rad in 1 s (past π: the angle is unwrapped) on a pendulum without gravity: the joint
    angle is the ramp (t − start)·4 rad/s to the Newton tolerance."""
    sys, hinge, motor = _driven(0.0, 0.1, "ramp", 1.0, 4.0)
    sys.gravity = None
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, outputs={"phi": lambda st: st.joint_angle(hinge)}).run(1.3)
    ref = np.clip((res.t - 0.1) * 4.0, 0.0, 4.0)
    assert res.outputs["phi"].max() > math.pi
    assert np.abs(res.outputs["phi"] - ref).max() <= newton_constraint_bound(sys, res.x) + sum_bound(3, 4.0)
    assert motor.profile_rate(0.5) == pytest.approx(4.0, rel=4 * EPS)   # angle·s'(u)/duration: exact but for rounding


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
