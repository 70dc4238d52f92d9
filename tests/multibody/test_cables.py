"""Cable loops (multibody.cables.CableLoop) against closed forms, solve_ivp and central differences.

References:
* a mass hanging in a V between two ground markers on one loop: the static
  equilibrium 2 T(z) z/ℓ(z) = m g with T = T₀ + k (2ℓ(z) − L₀), ℓ = √(d² + z²),
  solved by brentq (1e-14) — the damped run must settle on it;
* a mass on two vertical strands of a pretensioned loop, thrown up so that
  the loop goes slack: solve_ivp (DOP853, rtol 1e-11) of the 1-DOF piecewise
  ODE m z'' = −m g + 2 max(0, T₀ − 2 k z);
* the Jacobian: central differences of evaluate at ε = 1e-6, within their
  truncation ε²/6·|f‴| and round-off γ_n·|f|/ε
  (tests/multibody/bounds.py: ~1e-9 of |K| here, while a
  wrong or missing term of K is O(1) of it);
* energy: the trapezoidal rule (ρ∞ = 1) conserves the energy of an undamped
  conservative system to O(h²) without drift.

Round-off-level bounds (tests/tolerances.py) are built from the sizes of the
terms: a strand length ℓ = |p₂ − p₁| is within γ_3 + 2ε relative, so a loop
length L of a few strands within γ_6·L, and a tension T = T₀ + k(L − L₀)
within k·2γ_6·L (+ ε·T) of its exact value — e.g. 1000 N/m × 2.2 m × 2.7e-15
≈ 6e-12 N.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from core.errors import InputError
from multibody import CableLoop, GeneralizedAlpha, State, System, rigid_body
from tests.multibody.bounds import central_difference_bound
from tests.tolerances import EPS, gamma, sum_bound

G = 9.81


def _box(name="box", m=1.0, markers=None):
    return rigid_body(name, m, inertia=np.diag([0.02, 0.03, 0.04]), markers=markers or {"o": (0, 0, 0)})


@pytest.mark.roundoff
def test_static_equilibrium_of_a_mass_hanging_on_one_loop():
    """The loop's two strands hold a 1 kg mass in a V; with damping the run settles where
    2 T z/ℓ = m g (brentq). Settling: the vertical mode (stiffness 840 N/m, ω ≈ 29 rad/s) is damped by
    c (2z/ℓ)² at ζ ≈ 0.7, so after 2 s the residual motion is ~e^{−40} of the 0.01 m offset; the last step
    ends where the discrete equations hold to the Newton tolerance (1e-10 of the 0.42 m box size: ~4e-11 m,
    times dT/dz = 908 N/m: ~4e-8 N). 1e-7 m and 1e-5 N are far above both and far below the 0.01 m and 9 N
    by which the sag and the tension change."""
    m, d, z0, k, T0, c = 1.0, 1.0, 0.5, 1000.0, 2.0, 50.0
    box = _box(m=m)
    sys = System([box], gravity=(0, 0, -G))
    sys.set_initial(box, position=(0, 0, -z0))
    left, right = sys.ground.marker("left", (-d, 0, 0)), sys.ground.marker("right", (d, 0, 0))
    loop = sys.add_force(CableLoop("sling", [(left, box.marker("o")), (box.marker("o"), right)], k, T0, c))
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, outputs={"T": lambda st: loop.tension(st.t, st)}).run(2.0)
    L0 = loop.free_length
    # two strand lengths (γ_3 + 2ε each) summed, against hypot (1 ulp)
    assert L0 == pytest.approx(2 * math.hypot(d, z0), rel=gamma(6))
    # the pretension at assembly: T₀ + k (L − L₀) with L − L₀ zero up to the lengths' round-off
    assert res.outputs["T"][0] == pytest.approx(T0, rel=0, abs=k * 2 * sum_bound(6, L0) + EPS * T0)

    def balance(z):
        ell = math.hypot(d, z)
        return 2 * (T0 + k * (2 * ell - L0)) * z / ell - m * G

    z_eq = brentq(balance, z0, 2 * z0, xtol=1e-14)
    T_eq = T0 + k * (2 * math.hypot(d, z_eq) - L0)
    z_end = -res.body("box")["r"][-1, 2]
    assert abs(z_end - z_eq) < 1e-7, f"sag {z_end:.9f} m vs {z_eq:.9f} m"
    assert abs(res.outputs["T"][-1] - T_eq) < 1e-5, f"tension {res.outputs['T'][-1]:.7f} N vs {T_eq:.7f} N"
    assert abs(z_end - z0) > 1e-3                                        # it did move to get there
    # Symmetric: the two strands' x-forces cancel (±T d_x/ℓ with the same ℓ) and the y-forces are zero, so the
    # only sideways forcing is their round-off, ≤ 2γ_3·T ≈ 3e-14 N, on the undamped sideways mode (stiffness
    # 2T z²/ℓ³ ≈ 4 N/m): ~7e-15 m, a random walk over the 2000 steps at most √2000 times that (3e-13 m). A
    # sideways force of a wrong term (one strand's pull on the wrong marker) moves it by centimetres.
    k_side = 2 * T_eq * z_eq ** 2 / math.hypot(d, z_eq) ** 3
    assert np.abs(res.body("box")["r"][-1, :2]).max() <= math.sqrt(2000) * 2 * sum_bound(3, T_eq) / k_side


def _bouncer(k, T0, v0, m=1.0):
    """A mass on a loop of two vertical strands from two anchors 1 m above: L = 2(1 − z)."""
    box = _box(m=m, markers={"l": (-0.1, 0, 0), "r": (0.1, 0, 0)})
    sys = System([box], gravity=(0, 0, -G))
    sys.set_initial(box, velocity=(0, 0, v0))
    a1, a2 = sys.ground.marker("a1", (-0.1, 0, 1.0)), sys.ground.marker("a2", (0.1, 0, 1.0))
    loop = sys.add_force(CableLoop("loop", [(a1, box.marker("l")), (box.marker("r"), a2)], k, T0))
    return sys, loop


@pytest.mark.roundoff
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
    assert np.all(res.outputs["T"][slack] == 0.0)                        # max(0, ·): an exact zero
    # L = 2(1 − z) in exact arithmetic; L and L₀ (2 m) are each within γ_6·2 m, so slack (T₀ + k(L − L₀) ≤ 0)
    # puts z above T₀/2k less half their round-off (~3e-15 m)
    L0 = loop.free_length
    assert np.all(z[slack] >= T0 / (2 * k) - sum_bound(6, L0))
    T_ref = np.maximum(0.0, T0 - 2 * k * z)
    # T from the geometry: k·(the lengths' round-off) plus the rounding of T₀ − 2kz (terms ≤ 20 N): ~1e-12 N,
    # far below a wrong stiffness or strand count (newtons)
    T_tol = k * 2 * sum_bound(6, L0) + sum_bound(3, T0 + 2 * k * np.abs(z).max())
    assert np.abs(res.outputs["T"] - T_ref).max() <= T_tol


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
    """(Kfd, Cfd) and the bounds of their errors per column (tests/multibody/bounds.py)."""
    n = sys.n_w
    Kfd, Cfd = np.zeros((n, n)), np.zeros((n, n))
    Kb, Cb = np.zeros(n), np.zeros(n)
    scale = _force_scale(loop, State(sys, 0.0, x, w))
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0

        def fx(u, e=e):
            return loop.evaluate(0.0, State(sys, 0.0, sys.advance(x, u * e), w))

        def fw(u, e=e):
            return loop.evaluate(0.0, State(sys, 0.0, x, w + u * e))

        Kfd[:, i] = -(fx(eps) - fx(-eps)) / (2 * eps)
        Cfd[:, i] = -(fw(eps) - fw(-eps)) / (2 * eps)
        Kb[i] = central_difference_bound(fx, eps, scale)
        Cb[i] = central_difference_bound(fw, eps, scale)
    return Kfd, Cfd, Kb, Cb


def _strand_jacobians(loop, st):
    """[(J_s = Jp₂ − Jp₁ (3, n_w), n_s, ℓ_s)] and the raw tension T₀ + k(L − L₀) + c L̇."""
    geo, L, Ld = loop._strands(st)
    out = []
    for m1, m2, n, ell in geo:
        J = np.zeros((3, st.n_w))
        if m2.Jp is not None:
            J[:, m2.columns] += m2.Jp
        if m1.Jp is not None:
            J[:, m1.columns] -= m1.Jp
        out.append((J, n, ell))
    return out, loop._raw(L, Ld)


def _force_scale(loop, st):
    """The size of the terms of the generalized force: max over DOFs of Σ_s |T n_s|·|J_s| (N or N·m)."""
    strands, T = _strand_jacobians(loop, st)
    return float(sum(abs(T) * np.abs(n) @ np.abs(J) for J, n, _ in strands).max())


def _symmetry_bound(loop, st):
    """Round-off of K − Kᵀ: k a aᵀ is symmetric bitwise (a_i a_j = a_j a_i); each J_sᵀ B_s J_s, B_s = (T/ℓ_s)(I −
    n nᵀ), sums 3 × 3 products in an order that differs between (i, j) and (j, i): within γ_9·Σ|J||B||J| of the
    exact entry each way, and the strands' sum adds their number (γ_12)."""
    strands, T = _strand_jacobians(loop, st)
    S = sum(np.abs(J).T @ (abs(T / ell) * np.abs(np.eye(3) - np.outer(n, n))) @ np.abs(J) for J, n, ell in strands)
    return 2 * sum_bound(12, S)


@pytest.mark.roundoff
def test_jacobian_matches_central_differences():
    """K = k a aᵀ + Σ T/ℓ_s J_sᵀ(I − n nᵀ)J_s, C = c a aᵀ vs central differences of evaluate, each column within
    the difference's truncation and round-off bound (3e-6 N/m against |K| = 2.5e3 N/m; the geometric term T/ℓ
    alone is ~100 N/m, and a wrong or missing term is of that size or larger).
    Markers at the centres of mass: the whole K (the marker Jacobians are constant); markers off them: the
    translation columns (exact — Jp does not depend on r — while the rotation columns lack the turning moment
    arms, as documented); C at a moving state with damping."""
    sys, loop = _two_body_system(offsets=False)
    x, w0 = sys.x0, np.zeros(sys.n_w)
    st = State(sys, 0.0, x, w0)
    assert loop.tension(0.0, st) > 100.0
    K, C = loop.jacobian(0.0, st)
    Kfd, _, Kb, _ = _central_differences(sys, loop, x, w0)
    assert np.all(np.abs(K - Kfd) <= Kb), (np.abs(K - Kfd) / Kb).max()
    assert np.all(np.abs(K - K.T) <= _symmetry_bound(loop, st))
    # off-centre markers, damped, moving
    sys, loop = _two_body_system(offsets=True, damping=3.0)
    x, w = sys.x0, sys.w0
    K, C = loop.jacobian(0.0, State(sys, 0.0, x, np.zeros(sys.n_w)))
    Kfd, _, Kb, _ = _central_differences(sys, loop, x, np.zeros(sys.n_w))
    trans = np.r_[0:3, 6:9]
    assert np.all(np.abs(K[:, trans] - Kfd[:, trans]) <= Kb[trans])
    _, C = loop.jacobian(0.0, State(sys, 0.0, x, w))
    _, Cfd, _, Cb = _central_differences(sys, loop, x, w)
    # f is linear in w (c L̇): f‴ = 0 and the difference is exact up to its round-off
    assert np.all(np.abs(C - Cfd) <= Cb)
    # slack: no force, zero Jacobian
    loop.free_length *= 2.0
    st = State(sys, 0.0, x, w)
    assert loop.slack(0.0, st) and loop.tension(0.0, st) == 0.0
    assert not np.any(loop.evaluate(0.0, st)) and not np.any(loop.jacobian(0.0, st)[0])
    assert loop.potential_energy(0.0, st) == 0.0


@pytest.mark.roundoff
def test_marker_loads_balance_the_generalized_force():
    """The marker forces of marker_loads, mapped with Jpᵀ, give evaluate (to round-off), and a marker that
    ends two strands (a pulley) carries the sum of both strands' pulls."""
    sys, loop = _two_body_system(offsets=True)
    st = State(sys, 0.0, sys.x0, sys.w0)
    f = loop.evaluate(0.0, st)
    g = np.zeros(sys.n_w)
    for mk, F, M in loop.marker_loads(0.0, st):
        st.generalized_force(mk, F, M, out=g)
    # the same products T n_s·Jp summed per strand end (f) or per marker first (g): 8 strand ends, 3-term
    # products: each within γ_11·Σ|T n||Jp| of the exact force
    assert np.abs(f - g).max() <= 2 * sum_bound(11, _force_scale(loop, st))
    assert len(loop.markers) == 5                                        # g1, b1.p, b2.q, b1.q, g2
    T = loop.tension(0.0, st)
    for mk, F, _ in loop.marker_loads(0.0, st):
        if mk.body is None:
            # an end: one strand, F = T n with |n| = 1 to γ_3 + 2ε, and the norm's own rounding
            assert np.linalg.norm(F) == pytest.approx(T, rel=gamma(8))


@pytest.mark.roundoff
def test_energy_is_conserved_by_an_undamped_taut_loop():
    """A box swinging and spinning on a V of one loop (off-centre markers, gravity, never slack): with
    ρ∞ = 1 the total energy (kinetic + gravity + ½k(L − L₀ + T₀/k)²) is conserved to O(h²) without drift.

    The trapezoidal rule (x_{n+1} − x_n = h(v_n + v_{n+1})/2, the same for M v) changes the kinetic energy by
    Δx·(F_n + F_{n+1})/2 and the potential by −∫F·dx: a step's energy error is the trapezoidal quadrature error
    of the work, (h³/12) v·F''[v, v], which vanishes for a linear spring and alternates in sign over an
    oscillation (no drift). Its excursion is ~(h²/12)(k/ℓ)|v|³/ω: F'' ~ k/ℓ = 1.9e3 N/m² (the strands'
    geometric nonlinearity, ℓ ≈ 1.05 m), |v| ≤ 0.6 m/s, ω ≈ 50 rad/s (the stretching mode, k(2z/ℓ)² ≈ 2.5e3
    N/m): 6e-7 J at h = 1e-3, 3e-6 of the 0.22 J range of the kinetic energy (measured 1.9e-6). The bound 2e-5
    allows a factor ~7 on that order-of-magnitude constant; halving h from 2e-3 must divide the error by about
    4 (a drift would not follow h²)."""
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
        # at t = 0, L − L₀ = 0 up to the lengths' round-off (2γ_6 L₀), which E = ½k e², e = L − L₀ + T₀/k,
        # magnifies by 2/e (e = T₀/k = 5e-3 m): ~3e-12 relative; a wrong formula (no T₀/k) gives E = 0
        e0 = 10.0 / 2000.0
        rel = 2 * 2 * sum_bound(6, loop.free_length) / e0 + 4 * EPS
        assert res.energy["forces"][0] == pytest.approx(0.5 * 2000.0 * e0 ** 2, rel=rel)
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
