"""Joints, force elements, events, effects, counters, drift and the validity monitor.

Independent references: closed forms (harmonic oscillators, a free fall, a
compound pendulum), scipy solve_ivp (the pendulum's event time, the linear
modal model with K + K_geo), and counts of function calls for the effects.

Tolerances:
* time-step errors: the trapezoidal rule's (ρ∞ = 1) phase error (ωh)²/12
  per radian bounds the oscillator errors (2e-5 at ωh = 0.01 over 20 rad of
  a 0.1 m amplitude); each test says which ω, h and amplitude;
* quantities the discrete equations hold exactly (a closed joint, a welded
  angle): the Newton tolerance (tol = 1e-10 of each DOF's scale s_j), so a
  constraint row is within tol·Σ_j |G_ij| s_j of zero and a velocity within
  γ/(βh)·tol·s_j of its discrete value (tests/multibody/bounds.py);
* round-off (tests/tolerances.py) where the run is exact in exact
  arithmetic.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import multibody.dynamics
import multibody.markers
from core.errors import InputError
from multibody import (
    Event,
    FixedJoint,
    GeneralizedAlpha,
    GeometricStiffening,
    MarkerLoad,
    PrismaticJoint,
    RevoluteJoint,
    RotationalSpringDamper,
    SphericalJoint,
    SpringDamper,
    System,
    ValidityMonitor,
    ValidityWarning,
    flexible_body,
    rigid_body,
    rotation_about,
)
from multibody.benchmarks import lattice_panel_data, panel_chain
from tests.multibody.bodies import cantilever_data
from tests.multibody.bounds import newton_constraint_bound, newton_velocity_bound
from tests.multibody.test_pendulum import angles, orientation, pendulum, rod
from tests.tolerances import EPS, SAFETY, cond, solve_bound

G = 9.81


# ------------------------------------------------------------------ counters and drift
def test_counters_and_constraint_drift_of_a_panel_chain():
    """Two hinged flexible panels under gravity for 1 s: counters consistent, position drift at the Newton
    tolerance, velocity-level drift O(h²) (index 3 enforces g only) and bounded: halving h quarters it.

    The velocity-level residual G w of a second-order scheme that holds g = 0 at every step is ~C h² times
    the third time derivative of the hinge gap's motion, ~ω²·(ωL) with ω ≈ 2.3 rad/s the panels' largest
    angular rate and L = 2.5 m: h²·30 m/s³ = 3e-5 m/s at h = 1e-3 s (measured 9e-6); 1e-3 m/s leaves a factor
    30 for the O(1) constant C, and an open hinge would drift by ~ωL ~ 1 m/s."""
    data = lattice_panel_data(6)
    out = {}
    for h in (2e-3, 1e-3):
        sys = panel_chain(2, data, 6)
        res = GeneralizedAlpha(sys, h, rho_inf=0.9, output_every=5).run(1.0)
        c = res.counters
        assert c.steps == round(1.0 / h)
        assert c.newton_iterations >= c.steps and c.residual_evaluations == c.newton_iterations
        assert 1 <= c.factorizations == c.jacobian_evaluations < c.steps
        assert c.rejected_steps == 0
        # |g| of the accepted states: within the Newton tolerance's reach (3e-9 m here: the modal columns' scale
        # 2.5 m·√(m/M_qq) dominates the row sums)
        g_tol = newton_constraint_bound(sys, res.x)
        assert res.max_constraint <= g_tol, f"max |g| = {res.max_constraint:.3g} m (bound {g_tol:.3g})"
        # at the last iterate before the final correction δ: the factorised rows give g = c_x G_old δ, and
        # the exit test bounds c_x|δ_j|/s_j by tol: the same bound (G_old's rows are those of an earlier
        # configuration of the same lengths)
        assert res.newton_constraint <= g_tol, f"max |g| at the Newton iterates = {res.newton_constraint:.3g} m"
        out[h] = res.max_velocity_constraint
        assert res.ms_per_step > 0
    rate = math.log(out[2e-3] / out[1e-3]) / math.log(2.0)
    assert 1.5 < rate < 2.6, f"velocity-level drift {out}: observed order {rate:.2f}"
    assert out[1e-3] < 1e-3, f"max |G w| = {out[1e-3]:.3g} m/s"


# ------------------------------------------------------------------ effects
class _Count:
    def __init__(self, fn):
        self.fn, self.n = fn, 0

    def __call__(self, *a, **k):
        self.n += 1
        return self.fn(*a, **k)


@pytest.fixture
def counters(monkeypatch):
    c = {"elastic": _Count(multibody.dynamics.elastic_force), "damping": _Count(multibody.dynamics.damping_force),
         "gravity": _Count(multibody.dynamics.gravity_force),
         "interface_rotation": _Count(multibody.markers.rotation_and_tangent)}
    monkeypatch.setattr(multibody.dynamics, "elastic_force", c["elastic"])
    monkeypatch.setattr(multibody.dynamics, "damping_force", c["damping"])
    monkeypatch.setattr(multibody.dynamics, "gravity_force", c["gravity"])
    monkeypatch.setattr(multibody.markers, "rotation_and_tangent", c["interface_rotation"])
    return c


def _clamped(data, flexible=True, damping=False, kgeo=False, gravity=None):
    body = flexible_body(data, "beam", flexible=flexible, damping=damping, geometric_stiffening=kgeo)
    sys = System([body], gravity=gravity)
    root = body.marker("root")
    sys.add_joint(FixedJoint("base", sys.ground.marker("base", root.point), root))
    sys.add_force(MarkerLoad("tip", body.marker("tip"), force=(-1.0, 0.5, 0.2)))
    return sys, body


def test_effects_switched_off_are_never_evaluated(counters):
    data = cantilever_data(4, rayleigh=(1.0, 1e-4), geometric_stiffness=True)
    sys, body = _clamped(data)
    calls = [0]
    original = GeometricStiffening.matrix

    def counted(self, L):
        calls[0] += 1
        return original(self, L)

    GeometricStiffening.matrix = counted
    try:
        GeneralizedAlpha(sys, 1e-3).run(0.02)
        assert counters["damping"].n == 0 and counters["gravity"].n == 0 and calls[0] == 0
        assert counters["elastic"].n > 0 and counters["interface_rotation"].n > 0
        sys, body = _clamped(data, damping=True, kgeo=True, gravity=(0, 0, -G))
        GeneralizedAlpha(sys, 1e-3).run(0.02)
        assert counters["damping"].n > 0 and counters["gravity"].n > 0 and calls[0] > 0
        # flexibility off: no modal coordinates, no elastic force, no interface rotations
        for c in counters.values():
            c.n = 0
        sys, body = _clamped(data, flexible=False)
        assert body.n_modes == 0
        GeneralizedAlpha(sys, 1e-3).run(0.02)
        assert counters["elastic"].n == 0 and counters["interface_rotation"].n == 0
    finally:
        GeometricStiffening.matrix = original


@pytest.mark.roundoff
def test_geometric_stiffening_matches_the_prestressed_modal_model():
    """Axial tip compression P = 0.6 P_cr plus a lateral tip force: the modal response follows
    M q̈ + D q̇ + (K + K_geo(L)) q = Uᵀ F with K_geo(L) = −P K̂(tip.Fx) + F_y K̂(tip.Fy) + F_z K̂(tip.Fz).

    Time-step error: the lateral tip response is that of the second prestressed mode (50.8 Hz, ω = 319
    rad/s, ζ = α/2ω + βω/2 = 0.019; the 303 Hz mode carries 1.5 % of it and is damped within 6 ms), a step
    response static·(1 − e^{−ζωt} cos ωt) whose peak is ~2× the static deflection. At h = 2e-4 s the rule
    delays its phase by (ωh)²/12 = 3.4e-4 per radian; over ωt = 32 rad with the oscillation decaying as
    e^{−ζωt} the error reaches (ωh)²/12·ωt·e^{−ζωt}·½ = 2.9e-3 of the peak at t = 0.1 s (halving h quarters
    it). The bound 5e-3 allows 1.7× that; without K_geo the history differs by > 20 % of the peak."""
    data = cantilever_data(6, rayleigh=(2.0, 1e-4), geometric_stiffness=True)
    K = np.asarray(data["/reduced/stiffness"])
    Kx = np.asarray(data["/geometric_stiffness/tip.Fx"])
    mu = np.linalg.eigvals(np.linalg.solve(K, Kx)).real           # (K − P K̂x) x = 0: K⁻¹K̂x x = (1/P) x
    P_cr = 1.0 / mu.max()
    F = np.array([-0.6 * P_cr, 0.02 * P_cr / 100, 0.0])
    body = flexible_body(data, "beam", damping=True, geometric_stiffening=True)
    sys = System([body])
    root, tip = body.marker("root"), body.marker("tip")
    sys.add_joint(FixedJoint("base", sys.ground.marker("base", root.point), root))
    sys.add_force(MarkerLoad("P", tip, force=F))
    mon = ValidityMonitor(every=5)
    x0 = tip.point
    with pytest.warns(ValidityWarning, match="buckling"):
        res = GeneralizedAlpha(sys, 2e-4, rho_inf=1.0, monitor=mon,
                               outputs={"tip": lambda st: st.marker(tip).position - x0}).run(0.1)
    M, D = np.asarray(data["/reduced/mass"]), np.asarray(data["/reduced/damping"])
    Kg = sum(F[i] * np.asarray(data[f"/geometric_stiffness/tip.F{'xyz'[i]}"]) for i in range(3))
    # The monitor's load factor is that of the applied tip load (the frame is clamped: no inertia loads), the
    # largest eigenvalue of −K_geo(F) x = f K x; the lateral part of F shifts it from 0.6 only at second order
    # ((F_y/P)² ~ 1e-7). Both sides solve the same pencil: QZ eigenvalues to κ(K)·(backward error) relative
    # (K symmetric positive definite, κ(K) = 230; SAFETY for the load read back from the state).
    f_ref = float(np.max(scipy.linalg.eigvals(-Kg, K).real))
    assert abs(f_ref - 0.6) < 1e-3
    factors = [f[3] for f in mon.findings if f[2] == "buckling"]
    assert factors and all(abs(f / f_ref - 1) <= solve_bound(cond(K), safety=SAFETY) for f in factors), factors
    U = np.asarray(data["/interfaces/tip/motion"])[0:3]
    m = K.shape[0]
    A = np.linalg.inv(M)

    def rhs(t, y):
        return np.concatenate([y[m:], A @ (U.T @ F - (K + Kg) @ y[:m] - D @ y[m:])])

    sol = solve_ivp(rhs, (0, res.t[-1]), np.zeros(2 * m), method="Radau", rtol=1e-10, atol=1e-14, t_eval=res.t)
    ref = (U @ sol.y[:m]).T
    err = np.abs(res.outputs["tip"][:, 1] - ref[:, 1]).max() / np.abs(ref[:, 1]).max()
    assert err < 5e-3, f"lateral tip history differs by {err:.2e} of its peak"
    # without stiffening the history is another one (the comparison is sensitive to K_geo)
    lin = solve_ivp(lambda t, y: np.concatenate([y[m:], A @ (U.T @ F - K @ y[:m] - D @ y[m:])]), (0, res.t[-1]),
                    np.zeros(2 * m), method="Radau", rtol=1e-10, atol=1e-14, t_eval=res.t)
    assert np.abs((U @ lin.y[:m])[1] - ref[:, 1]).max() > 0.2 * np.abs(ref[:, 1]).max()


# ------------------------------------------------------------------ joints and force elements
def _slider(k, c):
    block = rigid_body("block", 1.0, markers={"m": (0, 0, 0)}, inertia=np.diag([0.1, 0.1, 0.1]))
    sys = System([block])
    sys.set_initial(block, position=(1.1, 0, 0))
    sys.add_joint(PrismaticJoint("slide", sys.ground.marker("rail", (1.1, 0, 0)), block.marker("m"), axis=(1, 0, 0)))
    sys.add_force(SpringDamper("spring", sys.ground.marker("anchor"), block.marker("m"), stiffness=k, damping=c,
                               free_length=1.0))
    return sys


@pytest.mark.parametrize("c", [0.0, 2.0])
def test_spring_damper_on_a_prismatic_joint(c):
    k, m, x0 = 100.0, 1.0, 0.1
    sys = _slider(k, c)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0).run(2.0)
    x = res.body("block")["r"][:, 0] - 1.0
    w = math.sqrt(k / m)
    z = c / (2 * m * w)
    wd = w * math.sqrt(1 - z * z)
    t = res.t
    ref = x0 * np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    # ω = 10 rad/s, h = 1e-3: (ωh)²/12 = 8.3e-6 per radian over 20 rad, 1.7e-4 rad of phase of the 0.1 m
    # amplitude: 1.7e-5 m (the damped case: less); 5e-5 m allows 3×
    assert np.abs(x - ref).max() < 5e-5, f"max error {np.abs(x - ref).max():.2e} m"
    # the rail holds y and z: the prismatic rows to the Newton tolerance (tests/multibody/bounds.py)
    assert np.abs(res.body("block")["r"][:, 1:]).max() <= newton_constraint_bound(sys, res.x)
    assert res.counters.factorizations <= 3                               # the spring's Jacobian is used


def _disk(k=0.0, c=0.0, torque=0.0, phi0=0.0):
    disk = rigid_body("disk", 2.0, inertia=np.diag([0.25, 0.25, 0.5]), markers={"axle": (0, 0, 0)})
    sys = System([disk])
    sys.set_initial(disk, orientation=rotation_about((0, 0, 1), phi0))
    hinge = sys.add_joint(RevoluteJoint("axle", sys.ground.marker("o"), disk.marker("axle"), axis=(0, 0, 1),
                                        initial_angle=phi0))
    spring = sys.add_force(RotationalSpringDamper("torsion", hinge, stiffness=k, damping=c, rest_angle=0.0,
                                                  torque=torque))
    return sys, hinge, spring


def test_rotational_spring_at_a_revolute_joint():
    sys, hinge, _ = _disk(k=8.0, phi0=0.2)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0, outputs={"phi": lambda st: st.joint_angle(hinge)}).run(3.0)
    ref = 0.2 * np.cos(4.0 * res.t)                                     # ω = √(k / I) = 4 rad/s
    # (ωh)²/12 = 1.3e-6 per radian over ωt = 12 rad: 1.6e-5 rad of phase of the 0.2 rad amplitude, 3.2e-6 rad;
    # 2e-5 allows 6×
    assert np.abs(res.outputs["phi"] - ref).max() < 2e-5


@pytest.mark.roundoff
def test_constant_torque_angle_is_continuous_past_pi():
    """φ = τt²/2I: the trapezoidal rule is exact for a constant acceleration, and the problem is linear (a spin
    about a principal axis that the hinge fixes: no gyroscopic term, the rotation's tangent operator is I), so
    the extrapolated ẇ is the solution and each step takes a single Newton correction of round-off size. What
    is left is round-off: each step rounds φ_{n+1} = φ_n + h(φ̇ ...) and φ̇_{n+1} to ~2ε of their sizes (φ ≤ 8
    rad, φ̇ ≤ 8 rad/s), and a rate error feeds the angle of every later step: N·2ε·(φ_max + hN φ̇_max) over
    the N = 2000 steps, SAFETY for the solves and arctan2: 2e-10 rad, where a wrong torque or inertia is off
    by radians."""
    sys, hinge, _ = _disk(torque=2.0)
    h, N = 1e-3, 2000
    res = GeneralizedAlpha(sys, h, rho_inf=1.0, outputs={"phi": lambda st: st.joint_angle(hinge)}).run(2.0)
    ref = 2.0 * res.t ** 2 / (2 * 0.5)                                  # φ = τ t² / 2I, 8 rad at t = 2 s
    assert res.outputs["phi"][-1] > 2 * np.pi
    assert res.counters.newton_iterations == res.counters.steps == N
    rate_max = 2.0 * res.t[-1] / 0.5
    tol = SAFETY * N * 2 * EPS * (ref.max() + h * N * rate_max)
    assert np.abs(res.outputs["phi"] - ref).max() <= tol


def test_spherical_pendulum_conserves_energy_and_vertical_momentum():
    r = rod("rod", 1.0, 1.0)
    sys = System([r], gravity=(0, 0, -G))
    sys.add_joint(SphericalJoint("ball", sys.ground.marker("o"), r.marker("a")))
    sys.set_initial(r, orientation=orientation(0.8), angular_velocity=(0, 0, 2.0))
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0, record_energy=True,
                           outputs={"Lz": lambda st: st.system.momentum(st)[1][2]}).run(3.0)
    E = res.energy["total"]
    Lz = res.outputs["Lz"]
    # Energy and the vertical angular momentum are first integrals; the trapezoidal rule keeps them to
    # O(h²) without drift, relative ~(Ωh)²/12 with Ω the largest angular rate (3 rad/s: 7.5e-7 at h = 1e-3);
    # SAFETY for the O(1) constant of that estimate
    Om = np.abs(res.body("rod")["omega"]).max()
    tol = SAFETY * (Om * 1e-3) ** 2 / 12
    assert np.abs(E - E[0]).max() < tol * np.abs(res.energy["kinetic"]).max()
    assert np.abs(Lz - Lz[0]).max() < tol * abs(Lz[0])
    assert np.ptp(angles(res, "rod")) > 0.1                            # it really swings


def test_fixed_joint_makes_one_rigid_body():
    """Two rods welded end to end (fixed joint) swing as one compound pendulum: φ'' = −(m g d / I_O) sin φ.

    ω = √(m g d/I_O) = 3.9 rad/s, h = 1e-3: (ωh)²/12 = 1.3e-6 per radian over ωt = 7.8 rad, 1e-5 rad of phase
    of the 0.9 rad amplitude: 9e-6 rad (the large amplitude slows the swing, which lowers it); 5e-5 allows 5×.
    The welded angle is held to the Newton tolerance (2e-10 rad here)."""
    r1, r2 = rod("r1", 1.0, 0.6), rod("r2", 0.5, 0.4)
    sys = System([r1, r2], gravity=(0, 0, -G))
    sys.add_joint(RevoluteJoint("pivot", sys.ground.marker("o"), r1.marker("a"), axis=(0, 1, 0)))
    sys.add_joint(FixedJoint("weld", r1.marker("b"), r2.marker("a")))
    phi0 = 0.9
    sys.set_initial(r1, orientation=orientation(phi0))
    sys.set_initial(r2, position=(0.6 * math.sin(phi0), 0, -0.6 * math.cos(phi0)), orientation=orientation(phi0))
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0).run(2.0)
    m, d = 1.5, (1.0 * 0.3 + 0.5 * 0.8) / 1.5
    I_O = 1.0 * 0.6 ** 2 / 3 + 0.5 * 0.4 ** 2 / 12 + 0.5 * 0.8 ** 2
    sol = solve_ivp(lambda t, y: [y[1], -m * G * d / I_O * math.sin(y[0])], (0, 2.0), [phi0, 0.0],
                    method="DOP853", rtol=1e-10, atol=1e-12, t_eval=res.t)
    assert np.abs(angles(res, "r1") - sol.y[0]).max() < 5e-5
    # the fixed joint's rotation rows are the relative angle (to first order): Newton's bound on them
    assert np.abs(angles(res, "r2") - angles(res, "r1")).max() <= newton_constraint_bound(sys, res.x)


# ------------------------------------------------------------------ events
def test_event_located_in_a_free_fall():
    ball = rigid_body("ball", 1.0, inertia=np.eye(3) * 0.01)
    sys = System([ball], gravity=(0, 0, -G))
    sys.set_initial(ball, position=(0, 0, 1.0))
    sys.add_event(Event("floor", lambda t, st: st.body("ball").r[2], direction=-1, terminal=True))
    integ = GeneralizedAlpha(sys, 1e-2, rho_inf=1.0)
    res = integ.run(2.0)
    t_hit = math.sqrt(2.0 / G)                     # the trapezoidal rule is exact for constant acceleration
    assert len(res.events) == 1 and res.events[0][1] == "floor"
    # so the error is the locator's: Illinois iterations until τ is known to the event's time_tolerance
    assert abs(res.events[0][0] - t_hit) <= sys.events[0].time_tolerance, res.events
    # the run stops at the accepted event step: the same float
    assert res.t[-1] == res.events[0][0] and "stopped by event" in res.message
    assert res.counters.event_trials > 0


def test_latch_event_locks_a_pendulum():
    """A pendulum released at 1 rad latches at the bottom (φ = 0): the event time equals solve_ivp's event,
    the hinge is replaced by a lock, the impact projection stops the rod and it stays at rest.

    Event time: the trapezoidal rule delays the swing's phase by (ωh)²/12 per radian (ω = √(3g/2ℓ) = 3.8
    rad/s; the large amplitude only slows it), so it reaches φ = 0 late by (ωh)²/12·t_event = 5e-7 s at h =
    1e-3; SAFETY for the estimate, plus the locator's time_tolerance. After the lock: the angle is the event's
    (φ̇·time_tolerance from zero) held by the fixed joint to the Newton tolerance, and the velocities are the
    Newton tolerance's (γ/(βh)·tol·1 rad, tests/multibody/bounds.py), where an unlocked rod swings at 3.7 rad/s."""
    sys = pendulum(1.0)
    r = sys.bodies[0]
    hinge = sys.joints[0]
    lock = sys.add_joint(FixedJoint("lock", sys.ground.marker("o2"), r.marker("a")))
    lock.active = False

    def engage(t, state, system):
        lock.define_frames(state.marker(lock.marker1).orientation, state.marker(lock.marker2).orientation)
        lock.active, hinge.active = True, False

    sys.add_event(Event("latch", lambda t, st: float(angles_state(st)), action=engage, direction=-1))
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0).run(1.5)
    k = 3 * G / 2
    ev = solve_ivp(lambda t, y: [y[1], -k * math.sin(y[0])], (0, 2), [1.0, 0.0], method="DOP853", rtol=1e-11,
                   atol=1e-13, events=lambda t, y: y[0]).t_events[0][0]
    assert len(res.events) == 1
    h, t_tol = 1e-3, sys.events[0].time_tolerance
    omega = math.sqrt(k)
    assert abs(res.events[0][0] - ev) < SAFETY * (omega * h) ** 2 / 12 * ev + t_tol, (res.events, ev)
    after = res.t > res.events[0][0] + 1e-3
    assert np.abs(res.body("rod")["omega"][after]).max() <= newton_velocity_bound(h, 1.0)
    rate = math.sqrt(2 * k * (1 - math.cos(1.0)))                      # φ̇ at the bottom (energy)
    g_tol = newton_constraint_bound(sys, res.x[after])
    assert np.abs(angles(res, "rod")[after]).max() <= rate * t_tol + g_tol
    assert len(res.lam[-1]) == 6 and len(res.lam[0]) == 5


def angles_state(st):
    A = st.body("rod").A
    return math.atan2(A[0, 0], -A[2, 0])


# ------------------------------------------------------------------ validity monitor
def test_monitor_warns_on_large_deformation():
    data = cantilever_data(4, EA=1e5, rayleigh=(5.0, 1e-3))
    body = flexible_body(data, "beam", damping=True)
    sys = System([body])
    root = body.marker("root")
    sys.add_joint(FixedJoint("base", sys.ground.marker("base", root.point), root))
    sys.add_force(MarkerLoad("push", body.marker("tip"), force=(0, 0, 100.0)))
    mon = ValidityMonitor(every=10)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ValidityWarning)
        res = GeneralizedAlpha(sys, 1e-3, monitor=mon).run(0.3)
    messages = [str(w.message) for w in caught if issubclass(w.category, ValidityWarning)]
    assert any("interface displacement" in m for m in messages) and any("interface rotation" in m for m in messages)
    assert len(messages) == 2                                              # once per body and kind
    assert res.monitor_maxima["beam"]["displacement"] > 0.05 * body.size
    assert {f[2] for f in res.warnings} == {"displacement", "rotation"}
    # a small load raises nothing
    sys2 = System([flexible_body(data, "beam")])
    root2 = sys2.bodies[0].marker("root")
    sys2.add_joint(FixedJoint("base", sys2.ground.marker("base", root2.point), root2))
    sys2.add_force(MarkerLoad("push", sys2.bodies[0].marker("tip"), force=(0, 0, 0.01)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ValidityWarning)
        GeneralizedAlpha(sys2, 1e-3, monitor=ValidityMonitor()).run(0.05)


# ------------------------------------------------------------------ input errors
def test_input_errors_name_the_input_and_the_fix():
    data = cantilever_data(4)
    b = flexible_body(data, "beam")
    with pytest.raises(InputError, match="no marker 'nose'"):
        b.marker("nose")
    with pytest.raises(InputError, match="both markers are on body 'beam'"):
        SphericalJoint("j", b.marker("root"), b.marker("tip"))
    with pytest.raises(InputError, match="give axis"):
        RevoluteJoint("j", System().ground.marker("o"), b.marker("root"))
    with pytest.raises(InputError, match="dt = -0.001"):
        GeneralizedAlpha(System([b]), -1e-3)
    with pytest.raises(InputError, match="rho_inf = 1.5"):
        GeneralizedAlpha(System([b]), 1e-3, rho_inf=1.5)
    with pytest.raises(InputError, match="/reduced/damping is zero"):
        flexible_body(data, "beam", damping=True)
    with pytest.raises(InputError, match="geometric_stiffness = true"):
        flexible_body(data, "beam", geometric_stiffening=True)
    with pytest.raises(InputError, match="modes = 9"):
        flexible_body(data, "beam", modes=9)
    sys = System([flexible_body(data, "beam")])
    with pytest.raises(InputError, match="q has 3 values, the body needs 4"):
        sys.set_initial("beam", q=[0, 0, 0])
        sys.assemble()
    # a joint whose markers are 0.5 m apart is not closed silently
    s2 = System([b])
    s2.add_joint(SphericalJoint("ball", s2.ground.marker("far", (0.5, 0, 0)), b.marker("root")))
    with pytest.raises(InputError, match="joint 'ball' is open by 0.5"):
        GeneralizedAlpha(s2, 1e-3).run(0.01)


@pytest.mark.roundoff
def test_step_by_step_equals_run():
    """initialize() + step() walks the same grid as run() (a solve_ivp-like stepping interface)."""
    res = GeneralizedAlpha(pendulum(0.5), 2e-3, rho_inf=0.8).run(0.2)
    integ = GeneralizedAlpha(pendulum(0.5), 2e-3, rho_inf=0.8)
    integ.initialize(0.0)
    while integ.t < 0.2 - 1e-12:
        assert integ.step()
    # t_target = t₀ + n·dt is rounded once and t + (t_target − t) once more: a few ulps from the literal 0.2
    assert abs(integ.t - 0.2) <= 4 * EPS * 0.2 and integ.counters.steps == 100
    # the same calls in the same order (run() steps with step()): bitwise equal
    assert np.array_equal(integ.x, res.x[-1])
