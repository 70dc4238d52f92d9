"""Transient nodal reference: Newmark / generalised-α against closed forms.

Independent references: the closed-form discrete dynamics of one mode of
the same finite-element model (its ω₁ from SLEPc): the average-acceleration
rule is the trapezoidal rule, so a mode with continuous pole s is integrated
with the pole s̃ = (2/Δt) artanh(sΔt/2) — the period elongation
T̃/T = ωΔt / (2 arctan(ωΔt/2)) ≈ 1 + (ωΔt)²/12 — and a harmonic force of
frequency Ω gets the continuous response at the pre-warped frequency
Ω̂ = (2/Δt) tan(ΩΔt/2) (bilinear transform). Exact energy conservation of the
trapezoidal rule for a linear undamped system; Euler–Bernoulli for the
inertial bending of a spinning arm.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from mpi4py import MPI

from meshes.errors import InputError
from reference.analyses import transient
from reference.case import parse_case
from reference.model import build_model
from reference.prescribed_motion import rotation
from reference.time_integration import (Scheme, amplification_matrix, newmark_period_ratio, sdof_step,
                                        spectral_radius, trapezoidal_pole)
from tests.conftest import ROOT, run_nomo, run_nomo_json

STEEL = "E=210e9,nu=0.3,rho=7850"
EXAMPLE = os.path.join(ROOT, "examples", "reference", "transient_cantilever.toml")


def bar_case(length=0.5, width=0.02, height=0.03, size=0.01, support="dirichlet", analysis=None, prescribed=None):
    """A steel bar (z = length), hexahedra of degree 1: small and fast; clamped at end0 unless prescribed."""
    raw = {"mesh": {"builder": "bar", "params": {"length": length, "width": width, "height": height},
                    "size": size, "hex": True, "order": 1},
           "element": {"degree": 1},
           "materials": {"steel": STEEL},
           "interfaces": {"root": {"surface": "end0"}, "tip": {"surface": "end1"}},
           "analysis": {"type": "transient", "dt": 1e-4, "t_end": 1e-3, **(analysis or {})}}
    if prescribed:
        raw["prescribed"] = prescribed
    elif support == "dirichlet":
        raw["supports"] = [{"interface": "root", "kind": "dirichlet"}]
    else:
        raw["supports"] = [{"interface": "root"}]   # exact Bᵀu = 0, all six components
    return parse_case(raw, source="bar-case")


@pytest.fixture(scope="module")
def clamped():
    """The clamped bar, its first eigenpair (ω₁ rad/s, M-normalised φ₁) and φ₁'s tip motion."""
    from reduction.eigen import solve_eigen

    model = build_model(bar_case(), MPI.COMM_WORLD)
    eig = solve_eigen(model.K, model.M, 1)
    phi = eig.vectors[0]
    tip = model.interfaces["tip"].motion(phi)
    k = int(np.argmax(np.abs(tip[:3])))
    return model, math.sqrt(eig.eigenvalues[0]), phi, k, tip[k]


def settings(model, **options):
    return transient.parse_options({"dt": 1e-4, "t_end": 1e-3, **options}, model.case.source)


def zero_crossings(t, q):
    """Times where q changes sign, by linear interpolation between samples."""
    i = np.nonzero(np.sign(q[:-1]) * np.sign(q[1:]) < 0)[0]
    return t[i] - q[i] * (t[i + 1] - t[i]) / (q[i + 1] - q[i])


def crossing_phase_error(theta: float) -> float:
    """Largest phase error (rad) of a linearly interpolated zero crossing of a sinusoid sampled every θ rad.

    Samples at phases π/2 − s and π/2 − s + θ of cos, s in (0, θ): the secant root is at
    λθ with λ = sin s / (sin s + sin(θ − s)); the error is |λθ − s| (≈ θ³/… for small θ).
    """
    s = np.linspace(0.0, theta, 2001)[1:-1]
    lam = np.sin(s) / (np.sin(s) + np.sin(theta - s))
    return float(np.max(np.abs(lam * theta - s)))


# ---------------------------------------------------------------- time_integration (pure numpy)
def test_chung_hulbert_coefficients_and_spectral_radius():
    """ρ∞ = 1 is the trapezoidal rule; the spectral radius at ωΔt → ∞ is ρ∞; ~1 at ωΔt → 0."""
    tr = Scheme.generalized_alpha(1.0)
    assert (tr.alpha_m, tr.alpha_f, tr.gamma, tr.beta) == pytest.approx((0.5, 0.5, 0.5, 0.25), abs=1e-15)
    for rho in (0.0, 0.5, 0.8, 1.0):
        sc = Scheme.generalized_alpha(rho)
        # The limit is a triple eigenvalue −ρ∞ (the scheme's design), approached like (ωΔt)^(-2/3)
        # (a perturbed Jordan block): within 2.2e-3 at ωΔt = 1e4, 1e-5 at 1e9.
        assert spectral_radius(sc, 1e9) == pytest.approx(rho, abs=1e-5)
        assert spectral_radius(sc, 1e-3) == pytest.approx(1.0, abs=1e-6)
    assert spectral_radius(Scheme.newmark(), 1e6) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("scheme", [Scheme.newmark(), Scheme.generalized_alpha(0.8), Scheme.generalized_alpha(0.0)])
def test_second_order_accuracy(scheme):
    """Damped oscillator over 0 < t < 1: the largest error against the exact solution falls
    as Δt² (rate fitted over four halvings)."""
    w, zeta = 2.0 * math.pi, 0.05
    wd = w * math.sqrt(1.0 - zeta**2)
    errs, dts = [], [1 / 50, 1 / 100, 1 / 200, 1 / 400]
    for dt in dts:
        state, err = (1.0, 0.0, -w * w), 0.0
        for n in range(1, round(1.0 / dt) + 1):
            state = sdof_step(scheme, w, zeta, dt, state)
            t = n * dt
            exact = math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta * w / wd * math.sin(wd * t))
            err = max(err, abs(state[0] - exact))
        errs.append(err)
    rate = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 1.9 < rate < 2.1, f"observed order {rate:.3f} (errors {errs})"


def test_average_acceleration_pole_closed_form():
    """The amplification matrix's physical eigenvalues are exp(s̃Δt), s̃ = (2/Δt) artanh(sΔt/2)."""
    w, zeta, dt = 2.0 * math.pi, 0.05, 0.05
    s = complex(-zeta * w, w * math.sqrt(1 - zeta**2))
    lam = np.linalg.eigvals(amplification_matrix(Scheme.newmark(), w * dt, zeta))
    z = lam[np.argmax(lam.imag)]
    assert np.log(z) / dt == pytest.approx(trapezoidal_pole(s, dt), rel=1e-12)
    x = w * dt
    assert newmark_period_ratio(x) == pytest.approx(x / (2 * math.atan(x / 2)), rel=1e-14)


# ---------------------------------------------------------------- the finite-element transient
def test_free_vibration_period_elongation(clamped):
    """First bending mode released from rest: period = 2π/ω₁ · ωΔt/(2 arctan(ωΔt/2)).

    ωΔt = 0.3 gives a 0.75 % elongation, ~100 times the measurement error: a zero
    crossing interpolated linearly is off by at most e(θ) rad of phase
    (crossing_phase_error), so the period over m half periods is off by at most
    2 e / (m π) relative. The elongation also matches (ωΔt)²/12 up to its
    next series term (ωΔt)⁴/180.
    """
    model, w1, phi, k, _ = clamped
    x = 0.3
    dt = x / w1
    T1 = 2 * math.pi / w1
    s = settings(model, dt=dt, t_end=10.5 * T1)
    u0 = phi.copy()
    u0.scale(1e-3)
    res = transient.integrate(model, s, u0=u0)
    q = res.histories["tip"][:, k]
    tc = zero_crossings(res.steps, q)
    m = len(tc) - 1
    assert m >= 19
    T_meas = 2.0 * (tc[-1] - tc[0]) / m
    ratio = newmark_period_ratio(x)
    tol = 2.0 * crossing_phase_error(x * ratio ** -1) / (m * math.pi) + 1e-9
    assert T_meas / (T1 * ratio) - 1.0 == pytest.approx(0.0, abs=tol), \
        f"measured period {T_meas:.9e} s, closed form {T1 * ratio:.9e} s (tol {tol:.1e})"
    assert T_meas / T1 - 1.0 == pytest.approx(x * x / 12, abs=x**4 / 180 + tol)
    assert res.summary["factorizations"] == 1


@pytest.mark.parametrize("support", ["dirichlet", "interface"])
def test_energy_conservation_undamped(support):
    """Unforced, undamped average acceleration: kinetic + strain energy constant over 1000 steps.

    The trapezoidal rule conserves the quadratic energy of a linear system exactly;
    1e-6 relative is the brief's bound, round-off gives ~1e-12. Released from the
    static tip-load shape (many modes). With interface supports the constraints
    Bᵀu = 0 hold to round-off at every step (their reactions do no work).
    """
    case = bar_case(length=0.3, size=0.015, support=support)
    model = build_model(case, MPI.COMM_WORLD)
    from reference.analyses.linear_static import solve

    f = model.interfaces["tip"].load_vector([0.0, 200.0, 0.0, 0.0, 0.0, 0.0])
    model.zero_dirichlet(f)
    u0, _ = solve(model, f)
    s = settings(model, dt=2e-5, t_end=2e-2)
    res = transient.integrate(model, s, u0=u0)
    assert s.n_steps == 1000
    E = res.extra["kinetic_energy"] + res.extra["strain_energy"]
    drift = np.max(np.abs(E - E[0])) / E[0]
    assert drift < 1e-6, f"energy drift {drift:.2e}"
    assert res.extra["kinetic_energy"].max() > 0.5 * E[0]   # it does move: energy goes back and forth
    if support == "interface":
        root = res.histories["root"]
        tip_scale = np.abs(res.histories["tip"][:, :3]).max()
        assert np.abs(root[:, :3]).max() < 1e-10 * tip_scale   # round-off of the Schur step


def test_rayleigh_decay_rate(clamped):
    """Damped mode: decay rate and frequency from the samples equal the trapezoidal map of
    s = −ζω + iω√(1−ζ²), ζ = α/(2ω) + βω/2; the log decrement matches 2πζ/√(1−ζ²).

    A single damped mode sampled every Δt obeys q_{n+1} = 2Re(z) q_n − |z|² q_{n−1}
    exactly; the least-squares fit of that recurrence gives z to round-off, so
    the closed form is checked to 1e-7. Expanding s̃ = s (1 + (sΔt)²/12 + …) for
    small ζ, the discrete log decrement is smaller than the continuous one by
    (ωΔt)²/6 (1.7e-3 at ωΔt = 0.1); asserted to 10 % of that term.
    """
    model, w1, phi, k, _ = clamped
    alpha, beta = 10.0, 2e-5
    zeta = alpha / (2 * w1) + beta * w1 / 2
    x = 0.1
    dt = x / w1
    s = settings(model, dt=dt, t_end=5 * 2 * math.pi / w1, rayleigh=[alpha, beta])
    u0 = phi.copy()
    u0.scale(1e-3)
    res = transient.integrate(model, s, u0=u0)
    q = res.histories["tip"][:, k]
    A = np.column_stack([q[1:-1], q[:-2]])
    c1, c2 = np.linalg.lstsq(A, q[2:], rcond=None)[0]
    modulus, angle = math.sqrt(-c2), math.acos(c1 / (2 * math.sqrt(-c2)))
    sigma, wd = -math.log(modulus) / dt, angle / dt
    s_tilde = trapezoidal_pole(complex(-zeta * w1, w1 * math.sqrt(1 - zeta**2)), dt)
    assert sigma == pytest.approx(-s_tilde.real, rel=1e-7)
    assert wd == pytest.approx(s_tilde.imag, rel=1e-7)
    delta = 2 * math.pi * sigma / wd
    assert delta / (2 * math.pi * zeta / math.sqrt(1 - zeta**2)) - 1 == pytest.approx(-x * x / 6, abs=x * x / 60)
    # Energy balance: E(t) + dissipated = E(0) (exact for the trapezoidal rule, trapezoidal dissipation).
    E = res.extra["kinetic_energy"] + res.extra["strain_energy"] + res.extra["damping_dissipation"]
    assert np.max(np.abs(E - E[0])) < 1e-9 * E[0]


def test_harmonic_steady_state(clamped):
    """Modal force M φ₁ sin Ωt (only mode 1 responds): the steady amplitude is
    1/|ω² − Ω̂² + 2iζωΩ̂| with the pre-warped Ω̂ = (2/Δt) tan(ΩΔt/2) — the bilinear
    transform is exact for the trapezoidal rule.

    ζ = 0.1 (mass-proportional), fitted over the last 3 periods after the free part
    has decayed by e^{−ζω t} < 1e-6; the fit at known Ω is exact for a sinusoid, so
    1e-5 relative covers the decayed transient. The continuous amplitude at Ω
    itself differs by O((ΩΔt)²).
    """
    model, w1, phi, k, tip_k = clamped
    zeta = 0.1
    alpha = 2 * zeta * w1
    Om = 0.8 * w1
    dt = 0.1 / Om
    t_end = 14.0 / (zeta * w1) + 3 * 2 * math.pi / Om
    s = settings(model, dt=dt, t_end=t_end, rayleigh=[alpha, 0.0])
    f = phi.duplicate()
    model.M.mult(phi, f)
    res = transient.integrate(model, s, extra_loads=[(lambda t: math.sin(Om * t), f)])
    t, q = res.steps, res.histories["tip"][:, k] / tip_k
    keep = t >= t_end - 3 * 2 * math.pi / Om
    A = np.column_stack([np.sin(Om * t[keep]), np.cos(Om * t[keep])])
    amp = np.linalg.norm(np.linalg.lstsq(A, q[keep], rcond=None)[0])
    Oh = 2 / dt * math.tan(Om * dt / 2)
    assert amp == pytest.approx(1 / abs(w1**2 - Oh**2 + 2j * zeta * w1 * Oh), rel=1e-5)
    assert amp == pytest.approx(1 / abs(w1**2 - Om**2 + 2j * zeta * w1 * Om), rel=(Om * dt) ** 2)


def test_generalized_alpha_mode_matches_amplification_matrix(clamped):
    """Generalised-α (ρ∞ = 0.5) on mode 1 at ω₁Δt = 0.3: after the spurious root has died out
    (its modulus is below 0.5 per step: 60 steps leave < 1e-18), the tip history is a damped
    sinusoid whose per-step factor z equals the physical eigenvalue of the scheme's 3×3
    amplification matrix at ω₁Δt (a closed form of the scalar recurrence) to 1e-7; the
    numerical damping is real (|z| < 1) and the energy decays as |z|^(2n)."""
    model, w1, phi, k, _ = clamped
    x, rho = 0.3, 0.5
    dt = x / w1
    s = settings(model, dt=dt, t_end=6 * 2 * math.pi / w1, method="generalized-alpha", rho_inf=rho)
    u0 = phi.copy()
    u0.scale(1e-3)
    res = transient.integrate(model, s, u0=u0)
    q = res.histories["tip"][60:, k]
    c1, c2 = np.linalg.lstsq(np.column_stack([q[1:-1], q[:-2]]), q[2:], rcond=None)[0]
    lam = np.linalg.eigvals(amplification_matrix(Scheme.generalized_alpha(rho), x))
    z = lam[np.argmax(lam.imag)]
    assert math.sqrt(-c2) == pytest.approx(abs(z), rel=1e-7)
    assert c1 == pytest.approx(2 * z.real, rel=1e-7)
    assert abs(z) < 1 - 1e-4
    E = res.extra["kinetic_energy"] + res.extra["strain_energy"]
    # E ∝ amplitude² = |z|^(2n); the sampled energy's phase dependence is O((ωΔt)² (1 − |z|)) per cycle.
    assert E[-1] / E[0] == pytest.approx(abs(z) ** (2 * s.n_steps), rel=1e-3)


def test_prescribed_spin_up_follows_rigid_rotation():
    """A short stiff arm whose root clamp turns by 90° about x with a smooth profile
    θ = Θ (t/T − sin(2πt/T)/(2π)): the tip centroid follows the rigid rotation.

    The deviation is the inertial bending of the arm under the angular acceleration
    θ̈ ≤ 2πΘ/T², a linearly varying load q(z) = ρA θ̈ z: Euler–Bernoulli tip
    deflection w = 11 ρA θ̈ L⁵/(120 EI) (8.1 µm here, 4e-5 of the tip travel).
    The load varies 80 times slower than the arm's first period, so the response is
    quasi-static: the deviation stays below 2 w (a dynamic load factor of at most
    2) and reaches at least w/3 (it is really computed; hexahedra of degree 1 are
    stiffer in bending than the beam). The tip's finite rotation equals θ to the
    same relative order.
    """
    L, T, TH = 0.2, 0.2, math.pi / 2
    profile = f"{TH}*(t/{T} - sin(2*pi*t/{T})/(2*pi))"
    case = bar_case(length=L, width=0.02, height=0.02, size=0.01,
                    prescribed=[{"interface": "root", "axis": [1, 0, 0], "angle": profile}],
                    analysis={"dt": 0.005, "t_end": T, "nonlinear": True})
    model = build_model(case, MPI.COMM_WORLD)
    res = transient.run(model)
    c, p = model.interfaces["tip"].centroid, model.interfaces["root"].point
    angle = case.prescribed[0].angle
    E, rho, A, I = 210e9, 7850.0, 0.02 * 0.02, 0.02**4 / 12
    w = 11 * rho * A * (2 * math.pi * TH / T**2) * L**5 / (120 * E * I)
    dev, rot_err = [], []
    for kk, t in enumerate(res.steps):
        rigid = rotation([1, 0, 0], angle(t)) @ (c - p) + p - c
        dev.append(np.linalg.norm(res.histories["tip"][kk, :3] - rigid))
        rot_err.append(np.linalg.norm(res.histories["tip"][kk, 3:] - np.array([angle(t), 0, 0])))
    assert res.histories["tip"][-1, 2] == pytest.approx(-L, rel=1e-3)      # the tip swung to z = 0, y = L
    assert w / 3 < max(dev) < 2 * w, f"max deviation {max(dev):.3e} m, Euler-Bernoulli {w:.3e} m"
    assert max(rot_err) < 2 * 4 * w / L
    assert res.summary["newton_iterations_max"] <= 20


@pytest.mark.parametrize("nonlinear", [False, True])
def test_static_start_stays_at_rest(nonlinear):
    """initial = "static" under a constant load is an equilibrium: the state does not move
    (to the solver and Newton tolerances: 1e-9 of the deflection)."""
    case = bar_case(length=0.3, size=0.015)
    raw = dict(case.raw)
    raw["loads"] = [{"interface": "tip", "force": [0.0, 50.0, 0.0]}]
    raw["analysis"] = {"type": "transient", "dt": 1e-4, "t_end": 2e-3, "initial": "static", "nonlinear": nonlinear,
                       "rtol": 1e-11}
    model = build_model(parse_case(raw, "static-start"), MPI.COMM_WORLD)
    res = transient.run(model)
    tip = res.histories["tip"][:, :3]
    assert np.abs(tip[0, 1]) > 1e-5
    assert np.abs(tip - tip[0]).max() < 1e-9 * np.abs(tip[0, 1])
    assert res.summary["initial_factorizations"] >= 1


def test_nonlinear_agrees_with_linear_at_small_amplitude(clamped):
    """A 1 N tip load (w/L ~ 1e-5): geometric nonlinearity changes the transverse response
    by O((w/L)²), so the nonlinear history equals the linear one to 1e-6 of its amplitude
    (the Newton tolerance); with newton = "keep" the tangent of step 1 serves the run."""
    model_lin, *_ = clamped
    raw = dict(model_lin.case.raw)
    raw["loads"] = [{"interface": "tip", "force": [0.0, 1.0, 0.0], "time": "sin(2*pi*200*t)"}]
    hist = {}
    for nonlinear in (False, True):
        raw["analysis"] = {"type": "transient", "dt": 1e-4, "t_end": 5e-3, "nonlinear": nonlinear, "newton": "keep",
                           "rayleigh": [5.0, 1e-6]}
        model = build_model(parse_case(raw, "small"), MPI.COMM_WORLD)
        res = transient.run(model)
        hist[nonlinear] = res.histories["tip"]
        if nonlinear:
            assert res.summary["factorizations"] <= 2
            assert res.summary["newton_iterations_max"] <= 3
    lin, nl = hist[False], hist[True]
    for cols in ([0, 1], [3, 4, 5]):      # transverse translations (m), rotations (rad)
        amp = np.abs(lin[:, cols]).max()
        assert np.abs(nl[:, cols] - lin[:, cols]).max() < 1e-6 * amp
    # Axially the nonlinear tip retreats by the foreshortening of the bent bar, (3/5) w²/L for
    # the static shape: second order, absent from the linear solution.
    w, L = np.abs(lin[:, 1]).max(), 0.5
    assert np.abs(nl[:, 2] - lin[:, 2]).max() < w * w / L


def test_linear_transient_rejects_large_prescribed_rotation():
    case = bar_case(prescribed=[{"interface": "root", "axis": [1, 0, 0], "angle": "10*t"}],
                    analysis={"dt": 0.01, "t_end": 0.1})
    model = build_model(case, MPI.COMM_WORLD)
    with pytest.raises(InputError, match=r"reaches 1 rad .*nonlinear = true"):
        transient.run(model)


@pytest.mark.parametrize("options, match", [
    ({"dt": 0.0, "t_end": 1.0}, r"dt = 0.0: must be a finite number > 0"),
    ({"dt": -1e-3, "t_end": 1.0}, r"dt = -0.001"),
    ({"dt": 1e-2, "t_end": 1e-3}, r"t_end = 0.001 s is shorter than one step dt = 0.01 s"),
    ({"t_end": 1.0}, r"dt is required"),
    ({"dt": 1e-3, "t_end": 1.0, "method": "rk4"}, r"method = 'rk4' is unknown \(methods: newmark, generalized-alpha\)"),
    ({"dt": 1e-3, "t_end": 1.0, "rho_inf": 0.5}, r"rho_inf is an option of method = \"generalized-alpha\""),
    ({"dt": 1e-3, "t_end": 1.0, "method": "generalized-alpha", "rho_inf": 1.5}, r"rho_inf = 1.5: must be a number in \[0, 1\]"),
    ({"dt": 1e-3, "t_end": 1.0, "beta": 0.0}, r"beta = 0.0: must be in \(0, 0.5\]"),
    ({"dt": 1e-3, "t_end": 1.0, "rayleigh": [1.0]}, r"rayleigh = \[1.0\]: give \[alpha, beta\]"),
    ({"dt": 1e-3, "t_end": 1.0, "damping_ratio": 0.02}, r"damping_ratio and damping_frequencies go together"),
    ({"dt": 1e-3, "t_end": 1.0, "initial": "moving"}, r"initial = 'moving'"),
    ({"dt": 1e-3, "t_end": 1.0, "field_every": 0}, r"field_every = 0"),
    ({"dt": 1e-3, "t_end": 1.0, "field_times": [2.0]}, r"field_times entry 2.0 s is after t_end"),
    ({"dt": 1e-3, "t_end": 1.0, "stepsize": 1}, r"unknown option 'stepsize' for transient"),
    ({"transient": {"dt": 1e-3}}, r"'transient' is a table \(\[analysis.transient\]\): transient options go directly"),
])
def test_bad_options(options, match):
    with pytest.raises(InputError, match=match):
        transient.parse_options(options, "case.toml")


def test_rayleigh_from_damping_ratio():
    a, b = transient.rayleigh_from_ratio(0.02, 5.0, 50.0)
    for f in (5.0, 50.0):
        w = 2 * math.pi * f
        assert a / (2 * w) + b * w / 2 == pytest.approx(0.02, rel=1e-14)


def test_bad_prescribed_tables():
    with pytest.raises(InputError, match=r"prescribed\[0\] interface = 'hub' is not defined"):
        bar_case(prescribed=[{"interface": "hub", "angle": "t"}])
    with pytest.raises(InputError, match=r"prescribed\[0\].axis = \[0.0, 0.0, 0.0\]: the rotation axis must be"):
        bar_case(prescribed=[{"interface": "root", "axis": [0, 0, 0], "angle": "t"}])


# ---------------------------------------------------------------- the command, 1 and 2 ranks
def test_example_two_ranks_match_one(tmp_path):
    """`nomo reference examples/reference/transient_cantilever.toml` (coarsened, 150 steps) on 1 and 2
    ranks: the same tip history to direct-solver round-off (1e-8 relative), fields as XDMF.
    The example's own check (suddenly applied load, damped): the peak tip deflection is
    the static one times the single-mode dynamic load factor 1 + exp(−πζ/√(1−ζ²)) within
    the 3 % the higher modes and the coarse mesh allow."""
    import h5py

    sets = ["--set", "mesh.size=0.02", "--set", "analysis.t_end=0.15", "--set", "analysis.field_every=50"]
    out1, out2 = tmp_path / "one.h5", tmp_path / "two.h5"
    s1 = run_nomo_json(["reference", EXAMPLE, "-o", out1, *sets], ranks=1)
    s2 = run_nomo_json(["reference", EXAMPLE, "-o", out2, *sets], ranks=2)
    assert s1["factorizations"] == s2["factorizations"] == 1
    with h5py.File(out1) as f1, h5py.File(out2) as f2:
        h1, h2 = f1["interfaces/tip/u"][()], f2["interfaces/tip/u"][()]
        assert h1.shape == (151, 3)
        scale = np.abs(h1).max()
        assert np.abs(h1 - h2).max() < 1e-8 * scale
    assert s2["field_file"] == str(tmp_path / "two_fields.xdmf")
    assert os.path.isfile(tmp_path / "two_fields.xdmf") and os.path.isfile(tmp_path / "two_fields.h5")
    # Timoshenko static tip deflection of the example (P = 100 N, 20 x 20 mm, L = 1 m, steel).
    static = 100 * 1.0**3 / (3 * 210e9 * 0.02**4 / 12) + 100 * 1.0 / (5 / 6 * 210e9 / 2.6 * 0.02**2)
    zeta = 0.02
    dlf = 1 + math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert np.abs(h1[:, 1]).max() == pytest.approx(dlf * static, rel=0.03)


SPIN_CASE = """
[mesh]
builder = "bar"
params = { length = 0.2, width = 0.02, height = 0.02 }
size = 0.01
hex = true
order = 1
[element]
degree = 1
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
[[prescribed]]
interface = "root"
axis = [1.0, 0.0, 0.0]
angle = "1.5707963267948966*(t/0.2 - sin(2*pi*t/0.2)/(2*pi))"
[[loads]]
interface = "tip"
force = [0.0, 0.0, 50.0]
follower = true
[analysis]
type = "transient"
dt = 0.005
t_end = 0.05
nonlinear = true
field_times = [0.025, 0.05]
"""


def test_nonlinear_two_ranks_match_one(tmp_path):
    """Nonlinear transient (driven spin-up, a suddenly applied follower load at the tip) on 1 and
    2 ranks: the same Newton path, the same finite-fit history to 1e-8 relative (measured 1e-15)."""
    import h5py

    case = tmp_path / "spin.toml"
    case.write_text(SPIN_CASE)
    s1 = run_nomo_json(["reference", case, "-o", tmp_path / "one.h5"], ranks=1)
    s2 = run_nomo_json(["reference", case, "-o", tmp_path / "two.h5"], ranks=2)
    assert s1["newton_iterations"] == s2["newton_iterations"]
    with h5py.File(tmp_path / "one.h5") as f1, h5py.File(tmp_path / "two.h5") as f2:
        for key in ("u", "rot"):
            h1, h2 = f1[f"interfaces/tip/{key}"][()], f2[f"interfaces/tip/{key}"][()]
            assert np.abs(h1 - h2).max() < 1e-8 * np.abs(h1).max()
        # at t = T/4 the clamp has turned by Θ (1/4 − 1/(2π)); the stiff arm's tip follows to ~1e-4
        theta = math.pi / 2 * (0.25 - 1 / (2 * math.pi))
        assert f1["interfaces/tip/rot"][-1, 0] == pytest.approx(theta, rel=1e-3)
    assert s2["field_steps"] == 2 and os.path.isfile(s2["field_file"])


def test_command_reports_bad_dt(tmp_path):
    proc = run_nomo(["reference", EXAMPLE, "-o", tmp_path / "x.h5", "--set", "analysis.dt=-0.001",
                     "--set", "mesh.size=0.05"], check=False)
    assert proc.returncode != 0
    assert "dt = -0.001: must be a finite number > 0" in proc.stderr + proc.stdout
