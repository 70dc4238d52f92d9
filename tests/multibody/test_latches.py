"""Latches (multibody.latches.Latch) and ConstantTorque on a disk turning about a fixed axle, no gravity.

References (closed forms): under the constant torque τ₀ the disk turns
φ = τ₀t²/2I, so it reaches the latch angle at t_L = √(2IΔφ/τ₀); after that
I φ̈ = τ₀ − k(φ − angle) − c φ̇: for c = 0 an oscillation of ω = √(k/I) about
angle + τ₀/k starting at φ = angle with φ̇ = τ₀t_L/I.
Tolerances: the trapezoidal rule (ρ∞ = 1) is exact for constant
acceleration, so t_L is located to the event's time_tolerance (1e-9 s), plus
the Newton tolerance's angle (tol·1 rad = 1e-10 rad) over the rate φ̇ at the
latch; before it the angle is exact up to round-off (the problem is linear
and the extrapolated ẇ exact: one correction of round-off size per step),
accumulated over the N steps as N·2ε·(φ_max + hN φ̇_max), times SAFETY.
After it the phase error is (ωh)²/12 per radian = 8.3e-6 at ωh = 0.01,
over the 13 rad to t = 2 s ≈ 1.1e-4 rad of phase, 3e-5 rad of angle at the
0.28 rad amplitude: bound 1e-4 rad, and the period to 1e-4 relative (the
linear interpolation of a crossing, where the curvature vanishes, adds
O((ωh)³)).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.errors import InputError
from multibody import ConstantTorque, GeneralizedAlpha, Latch, RevoluteJoint, System, rigid_body
from tests.multibody.bounds import NEWTON_TOL
from tests.tolerances import EPS, SAFETY


def _disk(torque):
    disk = rigid_body("disk", 2.0, inertia=np.diag([0.25, 0.25, 0.5]), markers={"axle": (0, 0, 0)})
    sys = System([disk])
    hinge = sys.add_joint(RevoluteJoint("axle", sys.ground.marker("o"), disk.marker("axle"), axis=(0, 0, 1)))
    drive = sys.add_force(ConstantTorque("drive", hinge, torque))
    return sys, hinge, drive


def _event_time_bound(latch, rate):
    """The locator's time_tolerance plus the Newton tolerance's angle (1 rad scale) over the rate φ̇ there."""
    return latch.event.time_tolerance + NEWTON_TOL / abs(rate)


@pytest.mark.roundoff
def test_latch_engages_at_the_closed_form_time_and_locks_with_its_spring():
    I, tau0, angle, k = 0.5, 2.0, 1.0, 50.0
    sys, hinge, _ = _disk(tau0)
    latch = Latch("lock", hinge, angle, k).attach(sys)
    assert latch.time is None and latch.event in sys.events and latch in sys.forces
    h = 1e-3
    res = GeneralizedAlpha(sys, h, rho_inf=1.0, outputs={"phi": lambda st: st.joint_angle(hinge),
                                                        "tau": lambda st: latch.torque(st.t, st)}).run(2.0)
    t_L = math.sqrt(2 * I * angle / tau0)
    assert latch.engaged and abs(latch.time - t_L) <= _event_time_bound(latch, tau0 * t_L / I), (latch.time, t_L)
    assert [e[1] for e in res.events] == ["latch lock"]                  # once: it does not fire again
    t, phi = res.t, res.outputs["phi"]
    before = t < latch.time
    N = int(before.sum())
    roundoff = SAFETY * N * 2 * EPS * (angle + h * N * tau0 * t_L / I)   # 1.2e-11 rad (module docstring)
    assert np.abs(phi[before] - tau0 * t[before] ** 2 / (2 * I)).max() <= roundoff
    assert np.all(res.outputs["tau"][before] == 0.0)
    w = math.sqrt(k / I)
    s = t[~before] - latch.time
    ref = angle + tau0 / k * (1 - np.cos(w * s)) + (tau0 * latch.time / I) / w * np.sin(w * s)
    err = np.abs(phi[~before] - ref).max()
    assert err < 1e-4, f"angle after latching off by {err:.2e} rad"
    # period from the upward crossings of the centre angle + τ₀/k
    y = phi[~before] - (angle + tau0 / k)
    i = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = s[i] - y[i] / (y[i + 1] - y[i]) * (s[i + 1] - s[i])
    assert len(tc) >= 3
    T = np.mean(np.diff(tc))
    assert abs(T - 2 * math.pi / w) < 1e-4 * 2 * math.pi / w, f"period {T:.7f} s vs {2 * math.pi / w:.7f} s"
    # the run is repeatable: a second run starts with the latch open
    res2 = GeneralizedAlpha(sys, h, rho_inf=1.0).run(0.5)
    assert not latch.engaged and latch.time is None and res2.events == []


def test_latch_with_capture_and_damping_in_the_negative_direction():
    """A negative torque turns the disk towards −0.8 rad; the latch captures it 0.05 rad early
    (t = √(2I·0.75/|τ₀|)) and its damped spring brings it to rest at angle + τ₀/k."""
    I, tau0, angle, k, c, cap = 0.5, -2.0, -0.8, 200.0, 8.0, 0.05
    sys, hinge, _ = _disk(tau0)
    latch = Latch("lock", hinge, angle, k, damping=c, capture=cap).attach(sys)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, outputs={"phi": lambda st: st.joint_angle(hinge)}).run(3.0)
    t_c = math.sqrt(2 * I * (abs(angle) - cap) / abs(tau0))
    assert abs(latch.time - t_c) <= _event_time_bound(latch, tau0 * t_c / I)
    # ζ = c / (2√(kI)) = 0.4, ω = 20 rad/s: after 2.4 s the transient is ~e^{−19} of the latching swing
    # (φ̇/ω ≈ 0.12 rad and the 0.06 rad offset: ~6e-10 rad), the equilibrium itself to the Newton tolerance
    assert abs(res.outputs["phi"][-1] - (angle + tau0 / k)) < 1e-7


def test_constant_torque_and_latch_input_errors():
    sys, hinge, drive = _disk(1.5)
    assert drive.k == 0 and drive.c == 0 and drive.tau0 == 1.5 and drive.jacobian(0.0, None) is None
    with pytest.raises(InputError, match="stiffness = 0"):
        Latch("l", hinge, 1.0, 0.0)
    with pytest.raises(InputError, match="initial angle"):
        Latch("l", hinge, 0.0, 10.0)
    with pytest.raises(InputError, match="capture = 2"):
        Latch("l", hinge, 1.0, 10.0, capture=2.0)
    from multibody import SphericalJoint
    with pytest.raises(InputError, match="needs a revolute joint"):
        Latch("l", SphericalJoint("s", hinge.marker1, hinge.marker2), 1.0, 10.0)


def test_two_latches_reached_at_the_same_instant_both_engage():
    """Two identical driven disks with a latch each reach their latch angle at the same instant (to round-off):
    both latches engage there, at the closed-form time, and both are recorded (the event handling once located
    the earliest crossing of a step and acted on it alone; the other's crossing, at the same time, was then never
    seen again and its latch never engaged)."""
    I, tau0, angle, k = 0.5, 2.0, 1.0, 50.0
    disks = [rigid_body(f"disk{i}", 2.0, inertia=np.diag([0.25, 0.25, 0.5]), markers={"axle": (0, 0, 0)})
             for i in range(2)]
    sys = System(disks)
    latches = []
    for i, d in enumerate(disks):
        sys.set_initial(d, position=(3.0 * i, 0, 0))
        hinge = sys.add_joint(RevoluteJoint(f"axle{i}", sys.ground.marker(f"o{i}", (3.0 * i, 0, 0)), d.marker("axle"),
                                            axis=(0, 0, 1)))
        sys.add_force(ConstantTorque(f"drive{i}", hinge, tau0))
        latches.append(Latch(f"lock{i}", hinge, angle, k).attach(sys))
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0).run(1.0)
    t_L = math.sqrt(2 * I * angle / tau0)
    for latch in latches:
        assert latch.engaged, [e for e in res.events]
        assert abs(latch.time - t_L) <= _event_time_bound(latch, tau0 * t_L / I), (latch.time, t_L)
    assert sorted(e[1] for e in res.events) == ["latch lock0", "latch lock1"]
