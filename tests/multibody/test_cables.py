"""Cable loops (multibody.cables.CableLoop) against closed forms, solve_ivp and central differences.

References:
* a mass hanging in a V between two ground markers on one loop: the static
  equilibrium 2 T(z) z/ℓ(z) = m g with T = T₀ + k (2ℓ(z) − L₀), ℓ = √(d² + z²),
  solved by brentq (1e-14) — the damped run must settle on it;
* a mass on two vertical strands of a pretensioned loop, thrown up so that
  the loop goes slack: solve_ivp (DOP853, rtol 1e-11) of the 1-DOF piecewise
  ODE m z'' = −m g + 2 max(0, T₀ − 2 k z);
* the Jacobian: central differences of evaluate (ε = 1e-6: truncation
  O(ε²) ~ 1e-12 relative, round-off ~1e-16/ε ~ 1e-10 relative);
* energy: the trapezoidal rule (ρ∞ = 1) conserves the energy of an undamped
  conservative system to O(h²) without drift.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from meshes.errors import InputError
from multibody import CableLoop, GeneralizedAlpha, State, System, rigid_body

G = 9.81


def _box(name="box", m=1.0, markers=None):
    return rigid_body(name, m, inertia=np.diag([0.02, 0.03, 0.04]), markers=markers or {"o": (0, 0, 0)})


def test_static_equilibrium_of_a_mass_hanging_on_one_loop():
    """The loop's two strands hold a 1 kg mass in a V; with damping the run settles where
    2 T z/ℓ = m g (brentq). Settling: the vertical mode (ω ≈ 20 rad/s) is damped at ζ ≈ 0.5, so after 2 s
    the residual motion is ~e^{−20} of the 0.02 m initial offset; 1e-7 m and 1e-5 N are far above it and
    far below the 0.02 m / 10 N the tension changes by."""
    m, d, z0, k, T0, c = 1.0, 1.0, 0.5, 1000.0, 2.0, 50.0
    box = _box(m=m)
    sys = System([box], gravity=(0, 0, -G))
    sys.set_initial(box, position=(0, 0, -z0))
    left, right = sys.ground.marker("left", (-d, 0, 0)), sys.ground.marker("right", (d, 0, 0))
    loop = sys.add_force(CableLoop("sling", [(left, box.marker("o")), (box.marker("o"), right)], k, T0, c))
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, outputs={"T": lambda st: loop.tension(st.t, st)}).run(2.0)
    assert loop.free_length == pytest.approx(2 * math.hypot(d, z0), rel=1e-14)
    assert res.outputs["T"][0] == pytest.approx(T0, rel=1e-12)           # the pretension at assembly
    L0 = loop.free_length

    def balance(z):
        ell = math.hypot(d, z)
        return 2 * (T0 + k * (2 * ell - L0)) * z / ell - m * G

    z_eq = brentq(balance, z0, 2 * z0, xtol=1e-14)
    T_eq = T0 + k * (2 * math.hypot(d, z_eq) - L0)
    z_end = -res.body("box")["r"][-1, 2]
    assert abs(z_end - z_eq) < 1e-7, f"sag {z_end:.9f} m vs {z_eq:.9f} m"
    assert abs(res.outputs["T"][-1] - T_eq) < 1e-5, f"tension {res.outputs['T'][-1]:.7f} N vs {T_eq:.7f} N"
    assert abs(z_end - z0) > 1e-3                                        # it did move to get there
    assert np.abs(res.body("box")["r"][-1, :2]).max() < 1e-10            # symmetric: no sideways drift


def _bouncer(k, T0, v0, m=1.0):
    """A mass on a loop of two vertical strands from two anchors 1 m above: L = 2(1 − z)."""
    box = _box(m=m, markers={"l": (-0.1, 0, 0), "r": (0.1, 0, 0)})
    sys = System([box], gravity=(0, 0, -G))
    sys.set_initial(box, velocity=(0, 0, v0))
    a1, a2 = sys.ground.marker("a1", (-0.1, 0, 1.0)), sys.ground.marker("a2", (0.1, 0, 1.0))
    loop = sys.add_force(CableLoop("loop", [(a1, box.marker("l")), (box.marker("r"), a2)], k, T0))
    return sys, loop


def test_loop_goes_slack_and_taut_again():
    """m z'' = −m g + 2 max(0, T₀ − 2 k z), thrown up at 1 m/s: taut oscillation (ω = √(4k/m) = 28 rad/s,
    amplitude 0.035 m) that passes the slack point z = T₀/2k = 0.0125 m each cycle. At h = 2.5e-4 the
    trapezoidal phase error (ωh)²/12 = 4.1e-6 rad per rad, over the ~25 rad of taut motion in 1.5 s ≈ 1e-4
    rad of phase, times the 0.035 m amplitude: 4e-6 m; the kinks (continuous force, jumping stiffness)
    add an O(h²) local error per crossing. 2e-5 m bounds both with margin."""
    m, k, T0, v0 = 1.0, 200.0, 5.0, 1.0
    sys, loop = _bouncer(k, T0, v0, m)
    res = GeneralizedAlpha(sys, 2.5e-4, rho_inf=1.0, output_every=4,
                           outputs={"slack": lambda st: float(loop.slack(st.t, st)),
                                    "T": lambda st: loop.tension(st.t, st)}).run(1.5)
    z = res.body("box")["r"][:, 2]
    sol = solve_ivp(lambda t, y: [y[1], -G + 2 * max(0.0, T0 - 2 * k * y[0]) / m], (0, 1.5), [0.0, v0],
                    method="DOP853", rtol=1e-11, atol=1e-13, t_eval=res.t, max_step=1e-3)
    err = np.abs(z - sol.y[0]).max()
    assert err < 2e-5, f"max |z − z_ref| = {err:.2e} m"
    slack = res.outputs["slack"] > 0.5
    assert slack.any() and (~slack).any()                                # it did go slack, and taut again
    assert np.all(res.outputs["T"][slack] == 0.0)
    assert np.all(z[slack] > T0 / (2 * k) - 1e-12)
    T_ref = np.maximum(0.0, T0 - 2 * k * z)
    assert np.abs(res.outputs["T"] - T_ref).max() < 1e-9                 # T from the (exact) geometry


def _two_body_system(offsets: bool, damping=0.0):
    """Two boxes, a loop ground → box1 → box2 (over a pulley on box1) → ground; markers at the
    centres of mass (offsets=False) or off them."""
    mk = {"p": (0.1, -0.05, 0.2), "q": (-0.1, 0.07, 0.1)} if offsets else {"p": (0, 0, 0), "q": (0, 0, 0)}
    b1, b2 = _box("b1", 1.0, dict(mk)), _box("b2", 2.0, dict(mk))
    sys = System([b1, b2])
    sys.set_initial(b1, position=(0.3, 0.1, -1.0), orientation=np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]))
    sys.set_initial(b2, position=(1.2, -0.2, -1.5), velocity=(0.3, -0.2, 0.5), angular_velocity=(0.2, 0.1, -0.4))
    g1, g2 = sys.ground.marker("g1", (0, 0, 0)), sys.ground.marker("g2", (1.5, 0.2, 0.1))
    loop = CableLoop("loop", [(g1, b1.marker("p")), (b1.marker("p"), b2.marker("q")), (b2.marker("q"), b1.marker("q")),
                              (b1.marker("q"), g2)], 500.0, 20.0, damping)
    sys.add_force(loop)
    sys.assemble()
    # stretch the loop (1.05 × L₀) so that the tension is well above zero
    loop.free_length /= 1.05
    return sys, loop


def _central_differences(sys, loop, x, w, eps=1e-6):
    n = sys.n_w
    Kfd, Cfd = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        fp = loop.evaluate(0.0, State(sys, 0.0, sys.advance(x, e), w))
        fm = loop.evaluate(0.0, State(sys, 0.0, sys.advance(x, -e), w))
        Kfd[:, i] = -(fp - fm) / (2 * eps)
        fp = loop.evaluate(0.0, State(sys, 0.0, x, w + e))
        fm = loop.evaluate(0.0, State(sys, 0.0, x, w - e))
        Cfd[:, i] = -(fp - fm) / (2 * eps)
    return Kfd, Cfd


def test_jacobian_matches_central_differences():
    """K = k a aᵀ + Σ T/ℓ_s J_sᵀ(I − n nᵀ)J_s, C = c a aᵀ vs central differences of evaluate (1e-7 relative:
    the differences are good to ~1e-10). Markers at the centres of mass: the whole K (the marker Jacobians
    are constant); markers off them: the translation columns (exact — Jp does not depend on r — while the
    rotation columns lack the turning moment arms, as documented); C at a moving state with damping."""
    sys, loop = _two_body_system(offsets=False)
    x, w0 = sys.x0, np.zeros(sys.n_w)
    st = State(sys, 0.0, x, w0)
    assert loop.tension(0.0, st) > 100.0
    K, C = loop.jacobian(0.0, st)
    Kfd, _ = _central_differences(sys, loop, x, w0)
    scale = np.abs(Kfd).max()
    assert np.abs(K - Kfd).max() < 1e-7 * scale, np.abs(K - Kfd).max() / scale
    assert np.abs(K - K.T).max() < 1e-12 * scale
    # off-centre markers, damped, moving
    sys, loop = _two_body_system(offsets=True, damping=3.0)
    x, w = sys.x0, sys.w0
    K, C = loop.jacobian(0.0, State(sys, 0.0, x, np.zeros(sys.n_w)))
    Kfd, _ = _central_differences(sys, loop, x, np.zeros(sys.n_w))
    trans = np.r_[0:3, 6:9]
    scale = np.abs(Kfd).max()
    assert np.abs(K[:, trans] - Kfd[:, trans]).max() < 1e-7 * scale
    _, C = loop.jacobian(0.0, State(sys, 0.0, x, w))
    _, Cfd = _central_differences(sys, loop, x, w)
    assert np.abs(C - Cfd).max() < 1e-7 * np.abs(Cfd).max()
    # slack: no force, zero Jacobian
    loop.free_length *= 2.0
    st = State(sys, 0.0, x, w)
    assert loop.slack(0.0, st) and loop.tension(0.0, st) == 0.0
    assert not np.any(loop.evaluate(0.0, st)) and not np.any(loop.jacobian(0.0, st)[0])
    assert loop.potential_energy(0.0, st) == 0.0


def test_marker_loads_balance_the_generalized_force():
    """The marker forces of marker_loads, mapped with Jpᵀ, give evaluate (to round-off), and a marker that
    ends two strands (a pulley) carries the sum of both strands' pulls."""
    sys, loop = _two_body_system(offsets=True)
    st = State(sys, 0.0, sys.x0, sys.w0)
    f = loop.evaluate(0.0, st)
    g = np.zeros(sys.n_w)
    for mk, F, M in loop.marker_loads(0.0, st):
        st.generalized_force(mk, F, M, out=g)
    assert np.abs(f - g).max() < 1e-12 * np.abs(f).max()
    assert len(loop.markers) == 5                                        # g1, b1.p, b2.q, b1.q, g2
    T = loop.tension(0.0, st)
    for mk, F, _ in loop.marker_loads(0.0, st):
        if mk.body is None:
            assert np.linalg.norm(F) == pytest.approx(T, rel=1e-12)      # an end: one strand


def test_energy_is_conserved_by_an_undamped_taut_loop():
    """A box swinging and spinning on a V of one loop (off-centre markers, gravity, never slack): with
    ρ∞ = 1 the total energy (kinetic + gravity + ½k(L − L₀ + T₀/k)²) is conserved to O(h²) without drift:
    measured 2e-6 of the kinetic energy's range at h = 1e-3 (bound 2e-5), and halving h from 2e-3 divides
    the error by about 4 (a drift would not follow h²)."""
    dev = {}
    for h in (2e-3, 1e-3):
        box = _box(markers={"a": (-0.1, 0, 0.05), "b": (0.1, 0, 0.05)})
        sys = System([box], gravity=(0, 0, -G))
        sys.set_initial(box, position=(0, 0, -0.6), velocity=(0.5, 0.3, 0), angular_velocity=(0.5, -1.0, 2.0))
        left, right = sys.ground.marker("left", (-1.0, 0, 0)), sys.ground.marker("right", (1.0, 0, 0))
        loop = sys.add_force(CableLoop("sling", [(left, box.marker("a")), (box.marker("b"), right)], 2000.0, 10.0))
        res = GeneralizedAlpha(sys, h, rho_inf=1.0, record_energy=True,
                               outputs={"T": lambda st: loop.tension(st.t, st)}).run(2.0)
        E, Ek = res.energy["total"], res.energy["kinetic"]
        assert res.outputs["T"].min() > 5.0                              # taut throughout
        dev[h] = np.abs(E - E[0]).max() / np.ptp(Ek)
        assert res.energy["forces"][0] == pytest.approx(10.0 ** 2 / (2 * 2000.0), rel=1e-12)
    assert dev[1e-3] < 2e-5, f"energy error {dev[1e-3]:.3g} of the kinetic energy's range"
    rate = math.log(dev[2e-3] / dev[1e-3]) / math.log(2.0)
    assert 1.5 < rate < 2.6, f"energy error {dev}: order {rate:.2f}"


def test_cable_input_errors_name_the_value_and_the_fix():
    box = _box(markers={"a": (0, 0, 0), "b": (1, 0, 0)})
    g = System().ground.marker("g")
    good = [(g, box.marker("a"))]
    with pytest.raises(InputError, match=r"cable loop 'c': stiffness = 0.*k = EA"):
        CableLoop("c", good, 0.0)
    with pytest.raises(InputError, match=r"pretension = -1"):
        CableLoop("c", good, 1.0, pretension=-1.0)
    with pytest.raises(InputError, match=r"damping = -2"):
        CableLoop("c", good, 1.0, damping=-2.0)
    with pytest.raises(InputError, match="no strands"):
        CableLoop("c", [], 1.0)
    with pytest.raises(InputError, match=r"strand 1 starts and ends at marker box.a"):
        CableLoop("c", good + [(box.marker("a"), box.marker("a"))], 1.0)
    with pytest.raises(InputError, match="pair of markers"):
        CableLoop("c", [(g, "a")], 1.0)
