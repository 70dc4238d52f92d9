"""Hard cases 10–12: the integrator's stiff modes, events and long runs.

10. Stiff modes. A lattice cantilever (2 m × 0.05 m × 0.05 m, 21 × 2 × 2 nodes, 2 kg,
    EA = 5e4 N; synthetic, no DOLFINx) keeps its 65 clamped-frame modes from 1.9 to 795 Hz and
    is integrated at Δt = 0.01 s, so ωΔt reaches 50 (8 times the 2π past which a mode is not
    resolved at all). Difficulty: an explicit scheme would blow up, and an implicit one either
    keeps such modes ringing forever (ρ∞ = 1) or must damp them as its theory says. The
    generalised-α amplification matrix of ẍ = −ω²x (built here from the scheme's four update
    equations, an implementation independent of multibody/integrator.py) has the spectral
    radius ρ(ωΔt) → ρ∞ as ωΔt → ∞: the numerical damping is (1 − ρ∞) per step on the stiff
    modes, none (ρ∞ = 1) on energy. The run's energy sequence of the 795 Hz mode must follow
    the matrix's prediction, and never grow. The low-frequency tip response under a smooth load
    changes by less than 1 % of its peak when the modes above 1/Δt = 100 Hz are dropped; the
    change is their quasi-static share Σ U²/ω² F(t), computed in closed form.
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from multibody import (
    CableLoop,
    FixedJoint,
    GeneralizedAlpha,
    Latch,
    MarkerLoad,
    RevoluteJoint,
    System,
    flexible_body,
    rigid_body,
)
from multibody.integrator import generalized_alpha_parameters
from multibody.synthetic import lattice, lattice_modal_data
from tests.multibody.bodies import cantilever_data, end_patches
from tests.multibody.bounds import newton_constraint_bound

pytestmark = pytest.mark.hard
G = 9.81

# ---------------------------------------------------------------- 10: stiff modes
H_STIFF = 0.01              # s: the step, ≫ 1/800 s
F_MAX_HZ = 800.0            # keep every clamped mode up to here


@functools.lru_cache(maxsize=None)
def _stiff_beam():
    lat = lattice((21, 2, 2), (2.0, 0.05, 0.05), mass=2.0, EA=5e4)
    M, K = lat.mass_matrix(), lat.stiffness_matrix()
    free = np.ones(lat.n_dofs, dtype=bool)
    for k in np.where(lat.nodes[:, 0] < 1e-9)[0]:
        free[3 * k:3 * k + 3] = False
    w2 = scipy.linalg.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], eigvals_only=True)
    n = int((np.sqrt(w2) / (2 * math.pi) <= F_MAX_HZ).sum())
    return lattice_modal_data(lat, end_patches(lat, 2.0), n, frame="clamped", frame_interface="root",
                              title="slender lattice cantilever")


def _clamped(data, modes=None, force=None, q0=None):
    body = flexible_body(data, "beam", modes=modes)
    sys = System([body])
    root = body.marker("root")
    sys.add_joint(FixedJoint("base", sys.ground.marker("base", root.point), root))
    if force is not None:
        sys.add_force(MarkerLoad("drive", body.marker("tip"), force=force))
    if q0 is not None:
        sys.set_initial(body, q=q0)
    return sys


def amplification_matrix(omega_h: float, rho_inf: float) -> np.ndarray:
    """Generalised-α (Arnold & Brüls form) on ẍ = −ω²x, h = 1: the map of (x, v/ω, ẇ/ω², a/ω²) over a step from
    (1 − α_m) a₁ + α_m a₀ = (1 − α_f) ẇ₁ + α_f ẇ₀, v₁ = v₀ + (1 − γ) a₀ + γ a₁, x₁ = x₀ + v₀ + (½ − β) a₀ + β a₁,
    ẇ₁ = −ω² x₁, written in scaled variables (X = x, V = v/ω, W = ẇ/ω², A = a/ω², Ω = ωh)."""
    am, af, gamma, beta = generalized_alpha_parameters(rho_inf)
    W2 = omega_h ** 2
    # unknowns (X1, V1, W1, A1); L · new = R · old
    L = np.array([[1.0, 0.0, 0.0, -beta * W2],
                  [0.0, 1.0, 0.0, -gamma * omega_h],
                  [1.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, -(1 - af), 1 - am]])
    R = np.array([[1.0, omega_h, 0.0, (0.5 - beta) * W2],
                  [0.0, 1.0, 0.0, (1 - gamma) * omega_h],
                  [0.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, af, -am]])
    return np.linalg.solve(L, R)


def spectral_radius(omega_h: float, rho_inf: float) -> float:
    return float(np.abs(np.linalg.eigvals(amplification_matrix(omega_h, rho_inf))).max())


@pytest.mark.parametrize("rho_inf", [1.0, 0.9, 0.5])
def test_stiff_mode_decays_as_the_spectral_radius_says(rho_inf):
    """The 795 Hz mode alone, released from rest at 1 mm of tip motion, at ωΔt = 50: its energy sequence
    against the amplification matrix applied to the same start. The mode is decoupled (clamped frame held
    still: M_qq = I, K diagonal), so the run's total energy is that mode's ½q̇² + ½ω²q² and the scheme on it
    is linear: they agree to the Newton tolerance (1e-10 of the 2 m body size in q, i.e. relative 2e-10/q),
    which over the 40 steps compared, while the energy stays above 1e-6 of the start, is below 1e-4 relative
    of √E; 1e-3 allows for the accumulation over the steps. A wrong α_m, α_f, γ or β changes ρ(ωΔt) by O(1e-2)
    per step, 40 steps of which change the energy by tens of percent. (The energy is not monotone: the
    non-normal matrix lets it overshoot in the first steps, ×1.02 at ρ∞ = 0.9 and ×10.6 at ρ∞ = 0.5, as
    predicted; it then decays as ρ(ωΔt)ⁿ, with ρ(50) = 0.942 at ρ∞ = 0.9.)"""
    data = _stiff_beam()
    j = data["/reduced/stiffness"].shape[0] - 1
    omega = math.sqrt(data["/reduced/stiffness"][j, j])
    assert omega * H_STIFF > 45.0
    U = np.asarray(data["/interfaces/tip/motion"])[0:3, j]
    q0 = np.zeros(j + 1)
    q0[j] = 1e-3 / np.linalg.norm(U)
    n = 40
    res = GeneralizedAlpha(_clamped(data, q0=q0), H_STIFF, rho_inf=rho_inf, record_energy=True).run(n * H_STIFF)
    assert res.success and len(res.t) == n + 1
    E = res.energy["total"]
    A = amplification_matrix(omega * H_STIFF, rho_inf)
    s = np.array([q0[j], 0.0, -q0[j], -q0[j]])          # a₀ = ẇ₀ = −ω²x₀ (consistent start)
    E_ref = []
    for _ in range(n + 1):
        E_ref.append(0.5 * omega ** 2 * (s[0] ** 2 + s[1] ** 2))
        s = A @ s
    E_ref = np.array(E_ref)
    keep = E_ref > 1e-6 * E_ref[0]
    assert keep.sum() >= 10
    assert np.abs(np.sqrt(E[keep]) - np.sqrt(E_ref[keep])).max() <= 1e-3 * math.sqrt(E_ref[0])
    # never grows beyond the theory: the matrix is not normal, so the mechanical energy may rise in the first
    # steps (overshoot of the consistent start: ×1.02 at ρ∞ = 0.9, ×10.6 at ρ∞ = 0.5, as the matrix predicts
    # and the run follows); it never exceeds that transient, and it ends below the start
    assert E.max() <= E_ref.max() * (1 + 2e-3) and E[-1] <= E[0] * (1 + 1e-6)
    # the stated damping: ρ(ωΔt) → ρ∞ as ωΔt → ∞ (closed form of the scheme), and the decay over the run
    # (at ωΔt = ∞ the root −ρ∞ is triple, so at 1e8 it is perturbed by O((ωΔt)^(−2/3)) = 5e-6)
    assert spectral_radius(1e8, rho_inf) == pytest.approx(rho_inf, abs=1e-4)
    rho = spectral_radius(omega * H_STIFF, rho_inf)       # 0.942 at ρ∞ = 0.9, ωΔt = 50: ρ∞ is approached from above
    if rho_inf < 1.0:
        assert rho < 1.0
        # a defective eigenvalue near ωΔt = ∞ allows a polynomial factor (≤ 1 + n) on top of ρⁿ
        assert math.sqrt(E[keep][-1] / E[0]) <= (1 + n) * rho ** np.nonzero(keep)[0][-1]
    else:
        assert E[-1] == pytest.approx(E[0], rel=1e-6)


def _smooth_load(F0, t_ramp):
    def F(t):
        ramp = 0.5 * (1 - math.cos(math.pi * t / t_ramp)) if t < t_ramp else 1.0
        return np.array([0.0, 0.0, F0 * ramp * (1.0 + 0.3 * math.sin(2 * math.pi * 0.5 * t))])
    return F


def test_dropping_the_stiff_modes_changes_the_low_frequency_response_by_their_static_share():
    """Tip z under a smooth 1 N load (ramp over 0.5 s, then 30 % at 0.5 Hz), 2 s at Δt = 0.01 s, ρ∞ = 0.9:
    all 65 modes (to 795 Hz) against the 11 below 1/Δt = 100 Hz. The dropped modes respond quasi-statically
    (the load's content lies below 2 Hz, ≥ 50× below them: dynamic amplification 1/(1 − (f/f_j)²) − 1
    < 4e-4), so the change is their static share Σ_dropped U_j² F(t)/ω_j², closed form; it must be below
    1 % of the peak, and the runs must differ from each other by that share to 10 % of it plus the
    residual ringing: the α_f-shifted load at the ramp's end and the 0.01 s step carry O(h/t_ramp) = 2 %
    of the share into the stiff modes' transient, damped at ρ ≈ 0.9 per step. Bounded: the tip stays
    below twice the static peak deflection (the largest dynamic amplification of an undamped linear
    system under a load rising from zero)."""
    data = _stiff_beam()
    freqs = np.asarray(data["/modes/frequencies_hz"])
    n_all = freqs.size
    n_low = int((freqs < 1.0 / H_STIFF).sum())
    assert freqs[-1] > 790.0 and n_low < n_all
    load = _smooth_load(1.0, 0.5)
    tips = {}
    for n in (n_all, n_low):
        sys = _clamped(data, modes=n, force=load)
        tip = sys.bodies[0].marker("tip")
        res = GeneralizedAlpha(sys, H_STIFF, rho_inf=0.9, record_energy=True,
                               outputs={"z": lambda st, tip=tip: st.marker(tip).position[2]}).run(2.0)
        assert res.success and np.all(np.isfinite(res.energy["total"]))
        tips[n] = res.outputs["z"] - res.outputs["z"][0]
    t = res.t
    Uz = np.asarray(data["/interfaces/tip/motion"])[2]
    w2 = np.diag(np.asarray(data["/reduced/stiffness"]))
    flex = Uz ** 2 / w2                                    # m/N per mode
    Fz = np.array([load(s)[2] for s in t])
    static_peak = flex.sum() * np.abs(Fz).max()
    assert np.abs(tips[n_all]).max() <= 2.0 * static_peak
    peak = np.abs(tips[n_low]).max()
    diff = tips[n_all] - tips[n_low]
    assert np.abs(diff).max() < 0.01 * peak, f"dropping the stiff modes changed the tip by {np.abs(diff).max():.3g} m"
    share = flex[n_low:].sum() * Fz
    assert np.abs(diff - share).max() <= 0.1 * np.abs(share).max(), (np.abs(diff - share).max(), share.max())


# ---------------------------------------------------------------- 11: events
def _spinning_disk(rate, angle, k, c):
    disk = rigid_body("disk", 2.0, inertia=np.diag([0.25, 0.25, 0.5]), markers={"axle": (0, 0, 0)})
    sys = System([disk])
    hinge = sys.add_joint(RevoluteJoint("axle", sys.ground.marker("o"), disk.marker("axle"), axis=(0, 0, 1)))
    sys.set_initial(disk, angular_velocity=(0, 0, rate))
    latch = Latch("lock", hinge, angle, k, damping=c).attach(sys)
    return sys, hinge, latch


@pytest.mark.parametrize("controlled", [False, True], ids=["fixed", "error-controlled"])
def test_latch_at_high_rate_is_found_and_its_damping_accounts_for_the_energy(controlled):
    """A disk (I = 0.5 kg·m²) spinning freely at 50 rad/s hits a latch at 1 rad: t_L = 1/50 s exactly (constant
    rate). The latch engages with zero spring energy (φ = angle), so it takes no impact loss; after it
    I φ̈ = −k(φ − angle) − c φ̇ (k = 50 N·m/rad, c = 2 N·m·s/rad: ω = 10 rad/s, ζ = 0.2), whose closed form
    φ − angle = (φ̇_L/ω_d) e^(−ζωs) sin(ω_d s) gives the energy E(s) = ½Iφ̇² + ½k(φ − angle)², the damping's
    dissipation being E₀ − E(s): kinetic + potential before = after + dissipation. Difficulty: 0.05 rad per
    1 ms step at the event, 625 J falling to 2 J in 3 s. Bounds: the event time to the locator's 1e-9 s plus
    the Newton tolerance's angle over the rate (2e-12 s); the energy to 1e-3 of E₀: the phase error
    (ωh)²/12 per radian at ωh ≤ 0.01 (fixed) over the 30 rad of oscillation is 2.5e-4 rad, a time shift of
    2.5e-5 s at |dE/dt| ≤ cφ̇² = 5000 J/s: 0.13 J = 2e-4 E₀, with the controlled steps (local error 1e-5)
    no larger. No stall: the controlled run takes fewer steps than the fixed one, none at the floor."""
    I, rate, angle, k, c = 0.5, 50.0, 1.0, 50.0, 2.0
    sys, hinge, latch = _spinning_disk(rate, angle, k, c)
    opts = dict(local_error_tol=1e-5, output_every=10) if controlled else dict(output_every=10)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0 if not controlled else 0.9, record_energy=True,
                           **opts).run(3.0)
    assert res.success and latch.engaged
    t_L = angle / rate
    assert abs(latch.time - t_L) <= latch.event.time_tolerance + 1e-10 / rate, (latch.time, t_L)
    assert [e[1] for e in res.events] == ["latch lock"]
    cnt = res.counters
    assert cnt.floor_steps == 0 and cnt.steps <= 3000 + 2
    assert [p["ended_by"] for p in res.phases] == ["latch lock", None]
    w = math.sqrt(k / I)
    zeta = c / (2 * math.sqrt(k * I))
    wd = w * math.sqrt(1 - zeta ** 2)
    s = np.maximum(res.t - t_L, 0.0)
    env = np.exp(-zeta * w * s)
    y = rate / wd * env * np.sin(wd * s)
    yd = rate * env * (np.cos(wd * s) - zeta * w / wd * np.sin(wd * s))
    E0 = 0.5 * I * rate ** 2
    E_ref = 0.5 * I * yd ** 2 + 0.5 * k * y ** 2
    dissipated = E0 - E_ref
    assert dissipated[-1] > 0.99 * E0                       # the latch's damping took almost all of it
    E = res.energy["total"]
    assert np.abs(E - E_ref).max() <= 1e-3 * E0, f"energy off the closed form by {np.abs(E - E_ref).max():.3g} J"
    if controlled:
        assert cnt.steps < 3000


def _bouncer(k, T0, v0, m=1.0):
    """A mass on a loop of two vertical strands from two anchors 1 m above: L = 2(1 − z) (test_cables)."""
    box = rigid_body("box", m, inertia=np.diag([0.02, 0.03, 0.04]), markers={"l": (-0.1, 0, 0), "r": (0.1, 0, 0)})
    sys = System([box], gravity=(0, 0, -G))
    sys.set_initial(box, velocity=(0, 0, v0))
    a1, a2 = sys.ground.marker("a1", (-0.1, 0, 1.0)), sys.ground.marker("a2", (0.1, 0, 1.0))
    loop = sys.add_force(CableLoop("loop", [(a1, box.marker("l")), (box.marker("r"), a2)], k, T0))
    return sys, loop


def _slack_intervals(flags):
    return int(np.sum(flags[1:] & ~flags[:-1]))


@pytest.mark.parametrize("controlled", [False, True], ids=["fixed", "error-controlled"])
def test_strands_that_go_slack_and_taut_repeatedly_keep_the_energy(controlled):
    """m z'' = −m g + 2 max(0, T₀ − 2kz) thrown up at 3 m/s (k = 200 N/m, T₀ = 5 N): the strands go slack at
    z = T₀/2k = 12.5 mm, the mass flies up about 0.45 m and falls back onto them, over and over (no damping).
    Difficulty: the force is continuous but its stiffness jumps from 800 N/m to 0 at every crossing,
    which a step over the kink does not see. Reference: solve_ivp (DOP853, rtol 1e-11) of the piecewise ODE:
    the same number of slack flights (none missed) and the energy ½mż² + mgz + T²/2k kept: the trapezoidal
    rule conserves it to O(h²) in the taut phases ((ωh)²/12 with ω = 28 rad/s: 4e-6 relative at
    h = 2.5e-4 s) and each kink adds an O(h²·k·z̄²)-size error; 1e-3 of the 4.56 J bounds both over the
    crossings of 2 s with margin (the controlled run, at steps up to 1e-3 s and ρ∞ = 0.9, is the larger), while a missed taut phase (the mass through the strands) changes it by O(1)."""
    m, k, T0, v0 = 1.0, 200.0, 5.0, 3.0
    sys, loop = _bouncer(k, T0, v0, m)
    opts = dict(local_error_tol=1e-5) if controlled else {}
    res = GeneralizedAlpha(sys, 2.5e-4, rho_inf=1.0 if not controlled else 0.9, output_every=4, record_energy=True,
                           outputs={"slack": lambda st: float(loop.slack(st.t, st))}, **opts).run(2.0)
    assert res.success and res.counters.floor_steps == 0
    z = res.body("box")["r"][:, 2]
    sol = solve_ivp(lambda t, y: [y[1], -G + 2 * max(0.0, T0 - 2 * k * y[0]) / m], (0, 2.0), [0.0, v0],
                    method="DOP853", rtol=1e-11, atol=1e-13, t_eval=res.t, max_step=1e-3)
    flights = _slack_intervals(res.outputs["slack"] > 0.5)
    assert flights >= 2 and flights == _slack_intervals(sol.y[0] > T0 / (2 * k))
    E = res.energy["total"]
    E0 = E[0]
    assert np.abs(E - E0).max() <= 1e-3 * abs(E0), np.abs(E - E0).max()
    # the trajectory: the taut phases' phase error (above, ~1e-4 rad per taut phase at 0.035 m amplitude) and
    # the kinks' O(h²) keep it within 1e-3 m, 0.2 % of the 0.45 m flights; a late or missed landing shifts the
    # next flight by the distance fallen in the delay (centimetres)
    assert np.abs(z - sol.y[0]).max() <= 1e-3


# ---------------------------------------------------------------- 12: long runs
def _flexible_double_pendulum(n_modes=2, start_deg=60.0):
    """Two lattice cantilevers (tests/multibody/bodies.py, EA = 1e5 N: clamped modes 10 and 18 Hz) hinged about
    y at their root interfaces, released straight along x at ``start_deg`` from the bottom (gravity turned in
    the x–z plane, so the links need no initial rotation)."""
    data = cantilever_data(n_modes, EA=1e5)
    b1, b2 = flexible_body(data, "link1"), flexible_body(data, "link2")
    th = math.radians(start_deg)
    sys = System([b1, b2], gravity=G * np.array([math.cos(th), 0.0, -math.sin(th)]))
    root, tip = b1.marker("root"), b1.marker("tip")
    sys.set_initial(b2, position=np.asarray(tip.point) - np.asarray(root.point))
    sys.add_joint(RevoluteJoint("j1", sys.ground.marker("o", root.point), root, axis=(0, 1, 0)))
    sys.add_joint(RevoluteJoint("j2", tip, b2.marker("root"), axis=(0, 1, 0)))
    return sys


def _long_run(rho_inf):
    sys = _flexible_double_pendulum()
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=rho_inf, output_every=10, record_energy=True).run(10.0)
    return sys, res


def test_flexible_double_pendulum_keeps_energy_and_joints_over_ten_thousand_steps():
    """10⁴ steps of 1 ms (10 s) of a chaotic double pendulum of flexible links at ρ∞ = 0.9 (the setting the
    docs recommend), no damping: the energy is a first integral and the joints hold exactly in the exact
    motion. Difficulty: 10 s of chaotic swinging at up to 20 J of kinetic energy, the links' vibration
    coupled to it, every joint error able to accumulate. Bounds: the constraint residual is enforced at every
    step (index 3), so max |g| stays at the Newton tolerance's size (tests/multibody/bounds.py, 5e-10 m here)
    at the end as at the start: no drift. The energy error is the scheme's O(h²) without drift — the
    pendulum's (Ωh)²/12 ≤ 1e-5 of the kinetic energy at joint rates Ω ≤ 11 rad/s (20 J on a 2 kg, 1 m link,
    I = mL²/3 about its hinge: Ω ≈ 8 rad/s), plus at most (ωh)²/12 ≤
    0.1 of the elastic energy exchanged (ωh ≤ 1 for the coupled vibration, a range of 8e-4 J) — and the
    numerical damping of ρ∞ = 0.9 on resolved motion, O((ωh)³); 1e-4 of the peak kinetic energy bounds the
    sum (3e-4 J) with margin, while a drift (as at ρ∞ = 1, next test) exceeds it within seconds."""
    sys, res = _long_run(0.9)
    assert res.success and res.counters.steps == 10000 and res.counters.rejected_steps == 0
    E = res.energy["total"]
    scale = res.energy["kinetic"].max()
    assert scale > 10.0                                           # it swings hard: the bound is not vacuous
    print(f"flexible double pendulum, rho_inf 0.9: energy error {np.abs(E - E[0]).max():.3g} J of {scale:.3g} J "
          f"kinetic; {res.summary()}")
    assert np.abs(E - E[0]).max() <= 1e-4 * scale, f"energy error {np.abs(E - E[0]).max():.3g} J"
    assert res.max_constraint <= newton_constraint_bound(sys, res.x), f"max |g| = {res.max_constraint:.3g}"


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="at rho_inf = 1 the index-3 trapezoidal rule leaves the constraint forces' "
                   "oscillation undamped: on the flexible double pendulum Newton fails on ~1000 steps (halved) and "
                   "the energy drifts by 1.5 J of 20 J within 10 s; use rho_inf <= 0.9 (docs/multibody.md)")
def test_flexible_double_pendulum_at_rho_one_keeps_its_energy():
    """The run above at ρ∞ = 1 (the non-dissipative trapezoidal rule), with the same bound (25 s)."""
    sys, res = _long_run(1.0)
    E = res.energy["total"]
    assert res.counters.rejected_steps == 0
    assert np.abs(E - E[0]).max() <= 1e-4 * res.energy["kinetic"].max()


@pytest.mark.slow
def test_coarse_deployment_over_500_s_keeps_its_joints_and_loses_energy_only_once_latched(tmp_path):
    """The 500 s solar-array deployment (scenes/library/solar_array_deployment.toml, default variant, body
    meshes at mesh.size 0.3 as `nomo demo`; Δt = 0.01 s, ρ∞ = 0.8: 50,000 steps, minutes). Difficulty: the
    longest run nomo makes, through the jump-out, 110 s of motor drive and seven latch shocks. Bounds: the
    joints hold to the Newton tolerance at every output (tests/multibody/bounds.py with the scene's tol),
    with no step at the floor and every hinge latched; once the root has latched the motor is off and the
    wing is an autonomous system with only dissipative elements left (hinge friction, latch and loop
    damping), so its energy (kinetic + elastic + the springs', loops' and latches' potential) must not rise
    above any earlier value by more than the scheme's O(h²) energy oscillation of the ringing: (ωh)²/12 ≤
    8e-3 at ωh ≤ 0.31 (the 1–5 Hz latch modes; the panel modes, 24 Hz and up, are damped by ρ∞) of the
    energy the ringing holds, which it dissipates by t = 500 s (E(t_latched) − min E): 1e-2 of that. Measured
    (printed with the drift): a rise of 1.8e-5 J against 0.0116 J dissipated, max |g| 4.9e-10 m."""
    from mpi4py import MPI

    from multibody.state import State
    from scenes.library import path_for
    from scenes.run import run_scene

    run = run_scene(path_for("solar_array_deployment"), str(tmp_path / "out"), comm=MPI.COMM_WORLD,
                    cache=str(tmp_path / "cache"), body_overrides={"mesh.size": 0.3}, plots=False)
    oc = run.outcome
    s, res, sys = oc.summary, oc.result, oc.setup.system
    assert res.success and s["t_end"] == pytest.approx(500.0)
    latch = s["latch_times_s"]
    assert all(v is not None for v in latch.values()), latch
    assert s["counters"].get("floor_steps", 0) == 0
    bound = newton_constraint_bound(sys, res.x[::10], tol=oc.setup.scene.solver["tol"])
    t_latched = max(latch.values()) + 1.0
    after = np.nonzero(res.t >= t_latched)[0]
    E = np.array([sys.energy(State(sys, float(res.t[i]), res.x[i], res.w[i]))["total"] for i in after])
    rise = float(np.max(E - np.minimum.accumulate(E)))          # the largest rise above any earlier value
    print(f"deployment 500 s: max |g| {res.max_constraint:.3g} m (bound {bound:.3g}); energy after the last "
          f"latch {E[0]:.6g} -> {E[-1]:.6g} J, largest rise {rise:.3g} J; {res.summary()}")
    assert res.max_constraint <= bound
    dissipated = E[0] - E.min()
    assert dissipated > 0.0
    assert rise <= 1e-2 * dissipated
