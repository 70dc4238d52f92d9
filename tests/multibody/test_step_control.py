"""Error-controlled steps (multibody/step_control.py) against independent references.

* The double pendulum (chaotic enough that the step size must follow the
  motion) against scipy's DOP853 at rtol 1e-10 (test_pendulum's reference):
  the global error falls as the local error tolerance tightens. With an
  O(h³) local error held at tol per step the steps number ∝ tol^(−1/3) and
  the global error ∝ N·tol ∝ tol^(2/3): the fitted slope of log(error)
  against log(tol) must lie in [0.4, 1.0] (2/3 with room for the
  controller's quantised sizes), and each decade must buy a smaller error.
* The estimate itself: for the undamped oscillator ẍ = −ω²x the scheme's
  one-step error is known by running the same step with 100 sub-steps
  (the trapezoidal rule's exact local error is h³/12 x⃛ + O(h⁴)); the
  estimate h²c_e(a₁ − a₀) with c_e = 1/12 at ρ∞ = 1 must match it to
  O(ωh) relative: within 10 % at ωh = 0.05.
* Events: the latch of test_latches (a disk under constant torque, closed
  form t_L = √(2IΔφ/τ₀)) located to the event's time tolerance plus the
  Newton tolerance's angle over the rate, the same bound as at fixed steps.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.errors import InputError
from multibody import GeneralizedAlpha, Latch
from multibody.step_control import StepController, error_constant
from tests.multibody.test_latches import _disk, _event_time_bound
from tests.multibody.test_pendulum import _ivp_double, angles, double_pendulum


def _double_error(tol):
    sys = double_pendulum(1.2, 0.3)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, output_every=100, local_error_tol=tol).run(2.0)
    phi1, phi2 = angles(res, "r1"), angles(res, "r2")
    ref = _ivp_double([1.2, 0.3, 0.0, 0.0], res.t)
    err = max(np.abs(phi1 - ref[0]).max(), np.abs(phi2 - ref[1]).max())
    return err, res


def test_error_falls_as_the_tolerance_tightens():
    tols = np.array([1e-3, 1e-4, 1e-5])
    errs, steps = [], []
    for tol in tols:
        err, res = _double_error(tol)
        errs.append(err)
        steps.append(res.counters.steps)
        c = res.counters
        assert c.floor_steps == 0 and c.min_step >= 1e-6 and c.max_step <= 0.1 + 1e-12
        assert len(res.phases) == 1 and res.phases[0]["steps"] == c.steps
        # the outputs land on the output times (dt · output_every = 0.1 s) exactly
        assert np.allclose(res.t, np.round(res.t / 0.1) * 0.1, rtol=0, atol=1e-12)
    assert errs[0] > errs[1] > errs[2], errs
    assert steps[0] < steps[1] < steps[2], steps
    slope = np.polyfit(np.log(tols), np.log(errs), 1)[0]
    assert 0.4 <= slope <= 1.0, f"error ∝ tol^{slope:.2f} (expected 2/3; errors {errs}, steps {steps})"


def test_local_error_estimate_matches_the_measured_one_step_error():
    """One step of ẍ = −ω²x from (x, v) = (0, v₀) (x⃛ = −ω²v₀ ≠ 0): the estimate vs the step's actual error."""
    from multibody import System, rigid_body
    from multibody.forces import SpringDamper

    m, k = 1.0, 4.0
    omega = math.sqrt(k / m)
    body = rigid_body("m", m, inertia=np.eye(3), markers={"c": (0, 0, 0)})
    sys = System([body])
    sys.add_force(SpringDamper("s", sys.ground.marker("o", (-1.0, 0, 0)), body.marker("c"), stiffness=k,
                               free_length=1.0))
    v0 = 0.05
    sys.set_initial(body, velocity=(v0, 0, 0))
    h = 0.05 / omega
    integ = GeneralizedAlpha(sys, h, rho_inf=1.0, tol=1e-14, monitor=None, local_error_tol=0.5)
    integ.initialize()
    a0 = integ.a.copy()
    assert integ._step(h)
    x_h = integ.x[0]
    est = h * h * error_constant(integ.gamma, integ.beta) * (integ.a[0] - a0[0])
    exact = v0 / omega * math.sin(omega * h)
    # the scheme's one-step error x_h − x(h) against the estimate (same sign, within O(ωh) = 5 % + margin)
    assert abs((x_h - exact) - est) <= 0.1 * abs(x_h - exact), (x_h - exact, est)
    assert error_constant(0.5, 0.25) == pytest.approx(1 / 12)


def test_latch_located_as_precisely_as_at_fixed_steps():
    I, tau0, angle, k = 0.5, 2.0, 1.0, 50.0
    sys, hinge, _ = _disk(tau0)
    latch = Latch("lock", hinge, angle, k).attach(sys)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0, output_every=10, local_error_tol=1e-4).run(1.5)
    t_L = math.sqrt(2 * I * angle / tau0)
    assert abs(latch.time - t_L) <= _event_time_bound(latch, tau0 * t_L / I), (latch.time, t_L)
    assert [e[1] for e in res.events] == ["latch lock"]
    # the phases: before and after the latch, the first ended by it
    assert [p["ended_by"] for p in res.phases] == ["latch lock", None]
    assert res.phases[0]["end"] == pytest.approx(latch.time, abs=1e-12)
    assert sum(p["steps"] for p in res.phases) == res.counters.steps
    # before the latch the motion is a constant acceleration: the estimate is zero, the steps grow to the ceiling
    assert res.phases[0]["max_step"] == pytest.approx(0.01)


def test_controller_inputs_are_checked():
    with pytest.raises(InputError, match="local_error_tol = 0"):
        StepController(0, 1e-3, 1e-2)
    with pytest.raises(InputError, match="dt_max = 0.1 s is longer than the output interval"):
        StepController(1e-4, 1e-3, 1e-2, dt_max=0.1)
    with pytest.raises(InputError, match=r"dt = 0.001 s \(the first step\) is outside"):
        StepController(1e-4, 1e-3, 1e-2, dt_min=2e-3)
    ctl = StepController(1e-4, 1e-3, 1e-2)
    assert ctl.fit(0.003, 0.01) == pytest.approx(0.0025)          # equal steps onto the output time
    assert ctl.next_size(1e-3, 0.9 ** 3 / 1.1 ** 3) == 1e-3          # growth below 25 % keeps h
    assert ctl.next_size(1e-3, 0.0) == 2e-3


def test_a_tolerance_out_of_reach_runs_at_the_floor_and_says_so():
    """tol 1e-12 cannot be met with dt_min = dt = 1e-3 s on the latching disk: the run does not stall, it takes
    the floor step and counts every such step (all steps after the latch, where the motion is an oscillation)."""
    sys, hinge, _ = _disk(2.0)
    latch = Latch("lock", hinge, 1.0, 50.0).attach(sys)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, output_every=10, local_error_tol=1e-12, dt_min=1e-3).run(1.5)
    assert latch.engaged and res.success
    c = res.counters
    assert c.floor_steps > 0 and c.error_rejections == 0        # at the floor a step is never rejected
    assert res.phases[-1]["floor_steps"] == c.floor_steps - res.phases[0]["floor_steps"]
    assert res.phases[-1]["floor_steps"] > 0.9 * res.phases[-1]["steps"]


def test_a_newton_failure_caps_the_next_sizes_until_it_is_raised_or_an_event_lifts_it():
    """The controller's cap after a Newton failure at h: the next sizes stay at or below h/1.25 however small
    the error, the cap grows by 1.25 after CAP_HOLD accepted steps, and reset_cap (an event) lifts it."""
    from multibody.step_control import CAP_HOLD, GROW_MIN

    ctl = StepController(1e-3, 1e-3, 0.1)
    assert ctl.next_size(0.01, 1e-9) == pytest.approx(0.02)          # no cap: the factor 2 of a tiny error
    ctl.newton_failed(0.05)
    sizes = [ctl.next_size(0.04, 1e-9) for _ in range(CAP_HOLD - 1)]
    assert max(sizes) == pytest.approx(0.05 / GROW_MIN)
    assert ctl.next_size(0.04, 1e-9) == pytest.approx(0.05)          # raised by 1.25 at the CAP_HOLD-th step
    ctl.newton_failed(0.01)                                           # a lower failure lowers the cap
    assert ctl.next_size(0.04, 1e-9) == pytest.approx(0.01 / GROW_MIN)
    ctl.newton_failed(1e-6)                                           # never below the floor dt_min = 1e-6
    assert ctl.next_size(0.04, 1e-9) == pytest.approx(ctl.dt_min)
    ctl.reset_cap()
    assert ctl.next_size(0.04, 1e-9) == pytest.approx(0.08)


def _oscillator_run(monkeypatch=None):
    from multibody import System, rigid_body
    from multibody.forces import SpringDamper

    body = rigid_body("m", 1.0, inertia=np.eye(3), markers={"c": (0, 0, 0)})
    sys = System([body])
    sys.add_force(SpringDamper("s", sys.ground.marker("o", (-1.0, 0, 0)), body.marker("c"), stiffness=4.0,
                               free_length=1.0))
    sys.set_initial(body, velocity=(0.05, 0, 0))
    return GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, tol=1e-12, monitor=None, output_every=100,
                            local_error_tol=1e-6).run(6.0)


def test_matrices_are_kept_per_step_size_and_the_run_is_unchanged(monkeypatch):
    """A linear oscillator under error control: its steps return to the same sizes (0.1 s / n), so the kept
    matrices are reused and the run refactorises on a small part of its steps; with nothing kept (every step
    factorises afresh) the run is the same, since Newton meets tol = 1e-12 (of the 1 m scale) either way: the
    same steps, and positions equal to 1e-9 m (1e3 × the tolerance over the ~10³ steps, far below the 1e-3 m
    a wrong matrix or a missed refresh would leave at this tolerance)."""
    kept = _oscillator_run()
    monkeypatch.setattr(GeneralizedAlpha, "_keep_matrix", lambda self, h: None)
    fresh = _oscillator_run()
    assert fresh.counters.factorizations >= fresh.counters.steps
    assert kept.counters.factorizations < 0.2 * kept.counters.steps, kept.counters
    assert kept.counters.steps == fresh.counters.steps
    assert np.abs(kept.x - fresh.x).max() < 1e-9
