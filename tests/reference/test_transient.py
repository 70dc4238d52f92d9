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

Round-off (tests marked ``roundoff``; tests/tolerances.py). ω₁ comes from a
shift-invert eigensolve: λ₁ = ω₁² is within BACKWARD·κ(K) (eig_bound with the
Rayleigh quotient λ_min(K) of the bending mode), κ(K) = 1.1e7 computed for
the clamped bar (fixture ``omega_error``), so ω₁ within half that, 1.2e-6;
SLEPc's own tolerance (1e-10 on the residual) adds ~1e-10. A time history of
n steps through one factorisation of the step matrix J = c_M M + c_C C + c_K K
carries at most n·β·κ(J) of its amplitude (each step's solve error is carried
on, not amplified: the schemes have spectral radius ≤ 1), κ(J) computed on
the free DOFs (:func:`kappa_step`). Closed forms that use ω₁ add ω₁'s error
times their sensitivity to it.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from reference.algebra.time_schemes import (
    Scheme,
    amplification_matrix,
    newmark_period_ratio,
    sdof_step,
    spectral_radius,
    trapezoidal_pole,
)
from reference.analyses.transient.analysis import integrate, run
from reference.analyses.transient.options import parse_options, rayleigh_from_ratio
from reference.case import parse_case
from reference.model import build_model
from reference.prescribed_motion import rotation
from tests.conftest import ROOT, run_nomo, run_nomo_json
from tests.reference.conditioning import CANTILEVER, bar_nodes, computed_extremes, computed_kappa
from tests.tolerances import EPS, SAFETY, eig_bound, solve_bound, sum_bound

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
    return parse_options({"dt": 1e-4, "t_end": 1e-3, **options}, model.case.source)


@pytest.fixture(scope="module")
def omega_error(clamped):
    """Relative round-off of ω₁ of the clamped bar: ½·BACKWARD·κ(K), κ(K) = 1.1e7 (module docstring)."""
    lam_max, lam_min = computed_extremes(clamped[0].K)
    return 0.5 * eig_bound(lam_max, lam_min)


def kappa_step(model, s) -> float:
    """κ of the step matrix J = c_M M + c_C (αM + βK) + c_K K of settings ``s`` on the free DOFs."""
    cm, cc, ck = s.scheme.jacobian_coefficients(s.dt)
    a, b = s.rayleigh
    return computed_kappa(model.K, model.M, (cm + cc * a) / (ck + cc * b))


def recurrence_fit(q):
    """(c1, c2, dc): least squares of q_{n+1} = c1 q_n + c2 q_{n−1}, and a bound dc on |δc1|, |δc2|.

    A single damped mode sampled every Δt obeys the recurrence exactly; the samples' deviation e from
    it (round-off of the run; other modes left in the start vector by the eigensolver) moves the fit by
    δc = A⁺e, ‖δc‖ ≤ ‖A⁺‖₂‖e‖₂. The fit's residual r is e's part outside range(A); noise that does not
    conspire with the sinusoid has as much inside, so ‖e‖ ≈ √2‖r‖, and SAFETY on top. Also returns
    ‖r‖/‖q‖, which the tests bound by the samples' round-off (a second mode in q would show there).
    """
    A = np.column_stack([q[1:-1], q[:-2]])
    (c1, c2), *_ = np.linalg.lstsq(A, q[2:], rcond=None)
    r = q[2:] - A @ np.array([c1, c2])
    dc = SAFETY * np.linalg.norm(np.linalg.pinv(A), 2) * math.sqrt(2) * np.linalg.norm(r)
    return c1, c2, dc, np.linalg.norm(r) / np.linalg.norm(q)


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


# ---------------------------------------------------------------- time_schemes (pure numpy)
@pytest.mark.roundoff
def test_chung_hulbert_coefficients_and_spectral_radius():
    """ρ∞ = 1 is the trapezoidal rule; the spectral radius at ωΔt → ∞ is ρ∞; ~1 at ωΔt → 0."""
    tr = Scheme.generalized_alpha(1.0)
    # Dyadic values from a few operations on O(1) numbers: a few roundings at most.
    assert (tr.alpha_m, tr.alpha_f, tr.gamma, tr.beta) == pytest.approx((0.5, 0.5, 0.5, 0.25), abs=sum_bound(4, 1.0))
    for rho in (0.0, 0.5, 0.8, 1.0):
        sc = Scheme.generalized_alpha(rho)
        # The limit is a triple eigenvalue −ρ∞ (the scheme's design), approached like (ωΔt)^(-2/3) (a
        # perturbed Jordan block; the coefficient is ≤ 1: 2.2e-3 at ωΔt = 1e4, 1e-4 at 1e6), so 1e-6 at
        # 1e9. There the computed eigenvalues of the 3 × 3 matrix A are those of A + E, ‖E‖ ~ ε‖A‖, and
        # a triple root moves by ‖E‖^(1/3) (≈ 9e-6 for ‖A‖ = 5.8): that, SAFETY inside the cube root,
        # dominates. A wrong limit (α_m, α_f of another family) is O(0.1) off.
        x = 1e9
        norm_a = np.linalg.norm(amplification_matrix(sc, x), 2)
        assert spectral_radius(sc, x) == pytest.approx(rho, abs=2 * x ** (-2 / 3) + (SAFETY * EPS * norm_a) ** (1 / 3))
        # ωΔt → 0: 1 − |z| = O((ωΔt)⁴) (generalised-α's dissipation; ≤ 0.5 (ωΔt)⁴ for ρ∞ ∈ [0, 1]); the
        # physical pair is split by 2ωΔt, so its round-off is ε‖A‖/(ωΔt), SAFETY: 2e-12 in all.
        x = 1e-3
        norm_a = np.linalg.norm(amplification_matrix(sc, x), 2)
        assert spectral_radius(sc, x) == pytest.approx(1.0, abs=x**4 + SAFETY * EPS * norm_a / x)
    # Average acceleration: |z| = 1 at every ωΔt. Near ωΔt = ∞ the pair nearly coalesces at −1, but |z|² of
    # a complex pair is the determinant of its real 2 × 2 Schur block, well conditioned: SAFETY·ε‖A‖.
    norm_a = np.linalg.norm(amplification_matrix(Scheme.newmark(), 1e6), 2)
    assert spectral_radius(Scheme.newmark(), 1e6) == pytest.approx(1.0, abs=SAFETY * EPS * norm_a)


@pytest.mark.parametrize("scheme", [Scheme.newmark(), Scheme.generalized_alpha(0.8), Scheme.generalized_alpha(0.0)])
def test_second_order_accuracy(scheme):
    """Damped oscillator over 0 < t < 1: the largest error against the exact solution falls
    as Δt² (rate fitted over four halvings). The next term of the error is (ωΔt)² smaller,
    ≤ 1.6e-2 at the coarsest step, so the fitted rate is 2 to ±0.1; a first-order scheme
    (γ ≠ ½) gives 1."""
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


@pytest.mark.roundoff
def test_average_acceleration_pole_closed_form():
    """The amplification matrix's physical eigenvalues are exp(s̃Δt), s̃ = (2/Δt) artanh(sΔt/2)."""
    w, zeta, dt = 2.0 * math.pi, 0.05, 0.05
    s = complex(-zeta * w, w * math.sqrt(1 - zeta**2))
    A = amplification_matrix(Scheme.newmark(), w * dt, zeta)
    lam, V = np.linalg.eig(A)
    z = lam[np.argmax(lam.imag)]
    # Exact in exact arithmetic. A simple eigenvalue of the 3 × 3 A is within ε‖A‖·κ(V) (Bauer–Fike), A's
    # entries within γ₉ of their sums; log z / Δt then relative to |log z| = |s̃|Δt = 0.31; SAFETY for
    # artanh and log: ~4e-13. The continuous pole s itself is (sΔt)²/12 = 8e-3 away.
    rel = SAFETY * sum_bound(9, np.linalg.norm(A, 2)) * np.linalg.cond(V) / (abs(z) * abs(np.log(z)))
    assert np.log(z) / dt == pytest.approx(trapezoidal_pole(s, dt), rel=rel)
    x = w * dt
    # The same closed form, evaluated the same way: a few roundings.
    assert newmark_period_ratio(x) == pytest.approx(x / (2 * math.atan(x / 2)), rel=sum_bound(4, 1.0))


# ---------------------------------------------------------------- the finite-element transient
@pytest.mark.roundoff
def test_free_vibration_period_elongation(clamped, omega_error):
    """First bending mode released from rest: period = 2π/ω₁ · ωΔt/(2 arctan(ωΔt/2)).

    ωΔt = 0.3 gives a 0.75 % elongation, ~100 times the measurement error: a zero
    crossing interpolated linearly is off by at most e(θ) rad of phase
    (crossing_phase_error), so the period over m half periods is off by at most
    2 e / (m π) relative. The elongation also matches (ωΔt)²/12 up to its
    next series term (ωΔt)⁴/180. Round-off (module docstring): the samples'
    n·β·κ(J) of the amplitude is a phase error of as many radians, and T₁ uses
    ω₁, off by its own round-off.
    """
    model, w1, phi, k, _ = clamped
    x = 0.3
    dt = x / w1
    T1 = 2 * math.pi / w1
    s = settings(model, dt=dt, t_end=10.5 * T1)
    u0 = phi.copy()
    u0.scale(1e-3)
    res = integrate(model, s, u0=u0)
    q = res.histories["tip"][:, k]
    tc = zero_crossings(res.steps, q)
    m = len(tc) - 1
    assert m >= 19
    T_meas = 2.0 * (tc[-1] - tc[0]) / m
    ratio = newmark_period_ratio(x)
    phase_roundoff = s.n_steps * solve_bound(kappa_step(model, s))
    tol = 2.0 * (crossing_phase_error(x * ratio ** -1) + phase_roundoff) / (m * math.pi) + omega_error
    assert T_meas / (T1 * ratio) - 1.0 == pytest.approx(0.0, abs=tol), \
        f"measured period {T_meas:.9e} s, closed form {T1 * ratio:.9e} s (tol {tol:.1e})"
    assert T_meas / T1 - 1.0 == pytest.approx(x * x / 12, abs=x**4 / 180 + tol)
    assert res.summary["factorizations"] == 1


@pytest.mark.roundoff
@pytest.mark.parametrize("support", ["dirichlet", "interface"])
def test_energy_conservation_undamped(support):
    """Unforced, undamped average acceleration: kinetic + strain energy constant over 1000 steps.

    The trapezoidal rule conserves the quadratic energy of a linear system exactly;
    1e-6 relative is the brief's bound. Released from the static tip-load shape
    (many modes). With interface supports the constraints Bᵀu = 0 hold to
    round-off at every step (their reactions do no work).

    Round-off: each step's solve leaves a residual force ≤ β‖J‖‖u‖ whose work on
    the step's Δu ≈ ω₁Δt·u changes E by ≤ 2β(‖J‖/λ_min(K))ω₁Δt of it; over 1000
    steps (ω₁Δt = 0.025, ‖J‖/λ_min(K) = 1.3e6) that is 6e-7 for β = 1e-14, the
    backward error MUMPS reports on these matrices (tests/tolerances.py), and
    1.4e-5 for the module's worst-case BACKWARD = 1e3·ε: the brief's 1e-6 is met
    with realistic, not with worst-case, round-off (seen: 3e-12 and 6e-12).
    """
    case = bar_case(length=0.3, size=0.015, support=support)
    model = build_model(case, MPI.COMM_WORLD)
    from reference.analyses.linear_static import solve

    f = model.interfaces["tip"].load_vector([0.0, 200.0, 0.0, 0.0, 0.0, 0.0])
    model.zero_dirichlet(f)
    u0, _ = solve(model, f)
    s = settings(model, dt=2e-5, t_end=2e-2)
    res = integrate(model, s, u0=u0)
    assert s.n_steps == 1000
    E = res.extra["kinetic_energy"] + res.extra["strain_energy"]
    drift = np.max(np.abs(E - E[0])) / E[0]
    assert drift < 1e-6, f"energy drift {drift:.2e}"
    assert res.extra["kinetic_energy"].max() > 0.5 * E[0]   # it does move: energy goes back and forth
    if support == "interface":
        root = res.histories["root"]
        tip_scale = np.abs(res.histories["tip"][:, :3]).max()
        # Round-off of the Schur step: Cᵀu to the rounding of sums over the root patch's 27 DOFs (3 × 3
        # nodes), terms ≤ the tip's displacement; the predictor carries each step's residue into the next,
        # so they add up over the steps: SAFETY·n·γ₂₇ = 6e-11 of the tip motion (seen: 7e-12). A penalty
        # without the Schur correction leaves O(1e-7).
        assert np.abs(root[:, :3]).max() <= SAFETY * s.n_steps * sum_bound(27, tip_scale)


@pytest.mark.roundoff
def test_rayleigh_decay_rate(clamped, omega_error):
    """Damped mode: decay rate and frequency from the samples equal the trapezoidal map of
    s = −ζω + iω√(1−ζ²), ζ = α/(2ω) + βω/2; the log decrement matches 2πζ/√(1−ζ²).

    A single damped mode sampled every Δt obeys q_{n+1} = 2Re(z) q_n − |z|² q_{n−1}
    exactly; the least-squares fit of that recurrence gives z to the samples'
    round-off (recurrence_fit), and the closed form, evaluated at ω₁, inherits
    ω₁'s error with a gain ≤ 2 (σ̃ ≈ α/2 + βω²/2, ω̃_d ≈ ω): a few 1e-6 in all,
    against the (ωΔt)²/12 = 8e-4 by which the continuous pole differs. Expanding
    s̃ = s (1 + (sΔt)²/12 + …) for small ζ, the discrete log decrement is smaller
    than the continuous one by (ωΔt)²/6 (1.7e-3 at ωΔt = 0.1); asserted to 10 %
    of that term (the next, (ωΔt)⁴/…, is 1e-5 of it).
    """
    model, w1, phi, k, _ = clamped
    alpha, beta = 10.0, 2e-5
    zeta = alpha / (2 * w1) + beta * w1 / 2
    x = 0.1
    dt = x / w1
    s = settings(model, dt=dt, t_end=5 * 2 * math.pi / w1, rayleigh=[alpha, beta])
    u0 = phi.copy()
    u0.scale(1e-3)
    res = integrate(model, s, u0=u0)
    q = res.histories["tip"][:, k]
    c1, c2, dc, misfit = recurrence_fit(q)
    assert misfit <= s.n_steps * solve_bound(kappa_step(model, s))   # one mode, to the samples' round-off
    modulus, angle = math.sqrt(-c2), math.acos(c1 / (2 * math.sqrt(-c2)))
    sigma, wd = -math.log(modulus) / dt, angle / dt
    s_tilde = trapezoidal_pole(complex(-zeta * w1, w1 * math.sqrt(1 - zeta**2)), dt)
    # σ = −ln√(−c2)/Δt: δσ = δc2/(2|c2|Δt); ω_d = acos(g)/Δt, g = c1/(2√(−c2)): δω_d = δg/(sin(ω_dΔt) Δt).
    d_sigma = dc / (2 * abs(c2) * dt) / sigma
    d_g = dc / (2 * modulus) + abs(c1) * dc / (4 * modulus**3)
    d_wd = d_g / (math.sin(angle) * angle)
    assert sigma == pytest.approx(-s_tilde.real, rel=d_sigma + 2 * omega_error)
    assert wd == pytest.approx(s_tilde.imag, rel=d_wd + 2 * omega_error)
    delta = 2 * math.pi * sigma / wd
    assert delta / (2 * math.pi * zeta / math.sqrt(1 - zeta**2)) - 1 == pytest.approx(-x * x / 6, abs=x * x / 60)
    # Energy balance: E(t) + dissipated = E(0) (exact for the trapezoidal rule, trapezoidal dissipation).
    # NOT a worst-case round-off bound (seen: 4.5e-11): each step's solve residual does work on Δu; for a
    # residual of random sign over the N = 1836 DOFs that is ~ε·κ(K)·ω₁Δt/√N = 5e-12 per step, 1e-10 over
    # 315 steps as a random walk, 2e-9 if they all add, and up to 2β·κ(K)·ω₁Δt per step if the residual
    # lines up with the mode. A dissipation not integrated by the trapezoidal rule is off by
    # O((ωΔt)²) = 1e-2 of the ~60 % dissipated.
    E = res.extra["kinetic_energy"] + res.extra["strain_energy"] + res.extra["damping_dissipation"]
    assert np.max(np.abs(E - E[0])) < 1e-9 * E[0]


@pytest.mark.roundoff
def test_harmonic_steady_state(clamped, omega_error):
    """Modal force M φ₁ sin Ωt (only mode 1 responds): the steady amplitude is
    1/|ω² − Ω̂² + 2iζωΩ̂| with the pre-warped Ω̂ = (2/Δt) tan(ΩΔt/2) — the bilinear
    transform is exact for the trapezoidal rule.

    ζ = 0.1 (mass-proportional), fitted over the last 3 periods after the free part
    has decayed by e^{−ζω t} < 1e-6; the fit at known Ω is exact for a sinusoid, so
    1e-5 relative covers the decayed transient. Round-off: the closed form uses ω₁
    (Ω = 0.8ω₁, α = 2ζω₁), whose error enters with the gain ∂ln amp/∂ln ω ≈
    2/(1 − 0.8²) = 5.6 (module docstring), and the samples' n·β·κ(J). The
    continuous amplitude at Ω itself differs by O((ΩΔt)²).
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
    res = integrate(model, s, extra_loads=[(lambda t: math.sin(Om * t), f)])
    t, q = res.steps, res.histories["tip"][:, k] / tip_k
    keep = t >= t_end - 3 * 2 * math.pi / Om
    A = np.column_stack([np.sin(Om * t[keep]), np.cos(Om * t[keep])])
    amp = np.linalg.norm(np.linalg.lstsq(A, q[keep], rcond=None)[0])
    Oh = 2 / dt * math.tan(Om * dt / 2)
    rel = 1e-5 + 5.6 * omega_error + s.n_steps * solve_bound(kappa_step(model, s))
    assert amp == pytest.approx(1 / abs(w1**2 - Oh**2 + 2j * zeta * w1 * Oh), rel=rel)
    assert amp == pytest.approx(1 / abs(w1**2 - Om**2 + 2j * zeta * w1 * Om), rel=(Om * dt) ** 2)


@pytest.mark.roundoff
def test_generalized_alpha_mode_matches_amplification_matrix(clamped, omega_error):
    """Generalised-α (ρ∞ = 0.5) on mode 1 at ω₁Δt = 0.3: after the spurious root has died out
    (its modulus is below 0.5 per step: 60 steps leave < 1e-18), the tip history is a damped
    sinusoid whose per-step factor z equals the physical eigenvalue of the scheme's 3×3
    amplification matrix at ω₁Δt (a closed form of the scalar recurrence) to the fit's
    round-off (recurrence_fit) plus ω₁'s error times z's sensitivity to ωΔt (~1e-7 for
    2Re z); the numerical damping is real (|z| < 1, by 1.4e-4) and the energy decays as
    |z|^(2n)."""
    model, w1, phi, k, _ = clamped
    x, rho = 0.3, 0.5
    dt = x / w1
    s = settings(model, dt=dt, t_end=6 * 2 * math.pi / w1, method="generalized-alpha", rho_inf=rho)
    u0 = phi.copy()
    u0.scale(1e-3)
    res = integrate(model, s, u0=u0)
    q = res.histories["tip"][60:, k]
    c1, c2, dc, misfit = recurrence_fit(q)
    assert misfit <= s.n_steps * solve_bound(kappa_step(model, s))   # one mode, to the samples' round-off

    def z_at(xx):
        lam = np.linalg.eigvals(amplification_matrix(Scheme.generalized_alpha(rho), xx))
        return lam[np.argmax(lam.imag)]

    z = z_at(x)
    # Sensitivity of z to ln(ωΔt), by central differences of the closed form (h = 1e-5: truncation 1e-10).
    dz = (z_at(x * (1 + 1e-5)) - z_at(x * (1 - 1e-5))) / 2e-5
    d_mod = dc / (2 * math.sqrt(-c2)) + abs(dz) * omega_error
    assert math.sqrt(-c2) == pytest.approx(abs(z), abs=d_mod)
    assert c1 == pytest.approx(2 * z.real, abs=dc + 2 * abs(dz.real) * omega_error)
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
    res = run(model)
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


@pytest.mark.roundoff
@pytest.mark.parametrize("nonlinear", [False, True])
def test_static_start_stays_at_rest(nonlinear):
    """initial = "static" under a constant load is an equilibrium: the state does not move,
    to the error of the static start, which then acts as a suddenly applied load (dynamic
    load factor ≤ 2), and of the steps.

    Linear: the static solve is within β·κ(K) (κ(K) = 1.2e6 on this bar) and each of the n
    steps adds β·κ(J): ~6e-7 of the deflection. Nonlinear: Newton's static state is within
    (its tolerance + the residual floor)/λ_min(K) of the equilibrium, the floor being
    10 × the strain round-off the analysis reports (reference/analyses/transient/system.py) or
    4ε‖K‖∞‖u‖∞; SAFETY for K_T vs K: ~2e-4. A start that is not the equilibrium of the
    loads at t = 0 (a0 ≠ 0, a time function applied) moves the tip by O(1) of itself."""
    case = bar_case(length=0.3, size=0.015)
    raw = dict(case.raw)
    raw["loads"] = [{"interface": "tip", "force": [0.0, 50.0, 0.0]}]
    raw["analysis"] = {"type": "transient", "dt": 1e-4, "t_end": 2e-3, "initial": "static", "nonlinear": nonlinear,
                       "rtol": 1e-11}
    model = build_model(parse_case(raw, "static-start"), MPI.COMM_WORLD)
    res = run(model)
    tip = res.histories["tip"][:, :3]
    assert np.abs(tip[0, 1]) > 1e-5
    s = settings(model, dt=1e-4, t_end=2e-3)
    lam_max, lam_min = computed_extremes(model.K)
    if nonlinear:
        from petsc4py import PETSc

        floor = max(10 * res.summary["internal_force_roundoff"],
                    4 * EPS * model.K.norm(PETSc.NormType.INFINITY) * np.abs(tip).max())
        start = SAFETY * (1e-11 * 50.0 + floor) / lam_min / np.abs(tip[0, 1])
    else:
        start = solve_bound(lam_max / lam_min)
    bound = 2 * start + s.n_steps * solve_bound(kappa_step(model, s))
    assert np.abs(tip - tip[0]).max() <= bound * np.abs(tip[0, 1])
    assert res.summary["initial_factorizations"] >= 1


def test_nonlinear_agrees_with_linear_at_small_amplitude(clamped):
    """A 1 N tip load (w/L ~ 1e-5): geometric nonlinearity changes the transverse response
    by O((w/L)²) = 1e-10, so the nonlinear history equals the linear one to 1e-6 of its
    amplitude; with newton = "keep" the tangent of step 1 serves the run.

    The 1e-6: Newton stops at rtol = 1e-8 of the step's force scale (~1 N), a state error
    ≤ 1e-8 N / λ_min(J) = 1e-14 m per step (λ_min(J) = 1.0e6 N/m at Δt = 1e-4) against a
    1e-5 m amplitude, 5e-8 over the 50 steps; the two runs' round-off, 2n·β·κ(J) with
    κ(J) = 7.8e3, 1.7e-7. Together 2.2e-7 (seen: 1e-9)."""
    model_lin, *_ = clamped
    raw = dict(model_lin.case.raw)
    raw["loads"] = [{"interface": "tip", "force": [0.0, 1.0, 0.0], "time": "sin(2*pi*200*t)"}]
    hist = {}
    for nonlinear in (False, True):
        raw["analysis"] = {"type": "transient", "dt": 1e-4, "t_end": 5e-3, "nonlinear": nonlinear, "newton": "keep",
                           "rayleigh": [5.0, 1e-6]}
        model = build_model(parse_case(raw, "small"), MPI.COMM_WORLD)
        res = run(model)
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
        run(model)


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
        parse_options(options, "case.toml")


def test_rayleigh_from_damping_ratio():
    a, b = rayleigh_from_ratio(0.02, 5.0, 50.0)
    for f in (5.0, 50.0):
        w = 2 * math.pi * f
        assert a / (2 * w) + b * w / 2 == pytest.approx(0.02, rel=1e-14)


def test_bad_prescribed_tables():
    with pytest.raises(InputError, match=r"prescribed\[0\] interface = 'hub' is not defined"):
        bar_case(prescribed=[{"interface": "hub", "angle": "t"}])
    with pytest.raises(InputError, match=r"prescribed\[0\].axis = \[0.0, 0.0, 0.0\]: the rotation axis must be"):
        bar_case(prescribed=[{"interface": "root", "axis": [0, 0, 0], "angle": "t"}])


# ---------------------------------------------------------------- the command, 1 and 2 ranks
@pytest.mark.roundoff
def test_example_two_ranks_match_one(tmp_path):
    """`nomo reference examples/reference/transient_cantilever.toml` (coarsened, 150 steps) on 1 and 2
    ranks: the same tip history to direct-solver round-off, fields as XDMF.
    The example's own check (suddenly applied load, damped): the peak tip deflection is
    the static one times the single-mode dynamic load factor 1 + exp(−πζ/√(1−ζ²)) within
    the 3 % the higher modes and the coarse mesh allow."""
    import h5py

    from reference.case import load_case

    sets = ["--set", "mesh.size=0.02", "--set", "analysis.t_end=0.15", "--set", "analysis.field_every=50"]
    out1, out2 = tmp_path / "one.h5", tmp_path / "two.h5"
    s1 = run_nomo_json(["reference", EXAMPLE, "-o", out1, *sets], ranks=1)
    s2 = run_nomo_json(["reference", EXAMPLE, "-o", out2, *sets], ranks=2)
    assert s1["factorizations"] == s2["factorizations"] == 1
    # Each run is within n·β·κ(J) of the exact discrete history (module docstring), κ(J) computed for the
    # example's step matrix (1.5e6): 2 × 150 × β·κ(J) = 1e-4 of the tip motion (seen: 1e-9, and 1e-8 was
    # within 10× of it); a partition error (a lost ghost contribution, a load on one rank only) is O(1e-2).
    model = build_model(load_case(EXAMPLE, {"mesh.size": 0.02, "analysis.t_end": 0.15}), MPI.COMM_WORLD)
    st = parse_options(model.case.options, model.case.source)
    with h5py.File(out1) as f1, h5py.File(out2) as f2:
        h1, h2 = f1["interfaces/tip/u"][()], f2["interfaces/tip/u"][()]
        assert h1.shape == (151, 3)
        scale = np.abs(h1).max()
        assert np.abs(h1 - h2).max() <= 2 * st.n_steps * solve_bound(kappa_step(model, st)) * scale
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


@pytest.mark.roundoff
def test_nonlinear_two_ranks_match_one(tmp_path):
    """Nonlinear transient (driven spin-up, a suddenly applied follower load at the tip) on 1 and
    2 ranks: the same Newton path, the same finite-fit history.

    Each step's state is a Newton zero of the computed residual, within (rtol·F + floor)/λ_min
    of the exact one (F ≲ 1e2 N the step's force scale, floor = 10 × the strain round-off the
    analysis reports, λ_min ≥ λ_min(K) = EI(βL)⁴/(N L³)), and the steps' errors add: for two
    runs of n steps, 2n·SAFETY times that, ~5e-8 m against a 28 mm motion; the fit's rotation
    moves by ‖c_rot‖₁ = 6/h m⁻¹ times it. Seen: 1e-15 relative. Equal iteration counts are no
    exact claim across partitions: each step stops at rtol, far from its neighbours' residuals
    (modified Newton reduces the residual ≥ 10× per iteration), while the partitions differ by
    round-off."""
    import h5py

    case = tmp_path / "spin.toml"
    case.write_text(SPIN_CASE)
    s1 = run_nomo_json(["reference", case, "-o", tmp_path / "one.h5"], ranks=1)
    s2 = run_nomo_json(["reference", case, "-o", tmp_path / "two.h5"], ranks=2)
    assert s1["newton_iterations"] == s2["newton_iterations"]
    E, h, L = 210e9, 0.02, 0.2
    n_nodes, _ = bar_nodes(L, h, h, 0.01, 1)
    lam_min = E * h**4 / 12 * CANTILEVER**4 / (n_nodes * L**3)
    floor = 10 * max(s1["internal_force_roundoff"], s2["internal_force_roundoff"])
    du = 2 * 10 * SAFETY * (1e-8 * 1e2 + floor) / lam_min          # 2 runs × 10 steps
    with h5py.File(tmp_path / "one.h5") as f1, h5py.File(tmp_path / "two.h5") as f2:
        for key, bound in (("u", du), ("rot", 6 / h * du)):
            h1, h2 = f1[f"interfaces/tip/{key}"][()], f2[f"interfaces/tip/{key}"][()]
            assert np.abs(h1 - h2).max() <= bound, (key, np.abs(h1 - h2).max(), bound)
        # at t = T/4 the clamp has turned by Θ (1/4 − 1/(2π)); the stiff arm's tip follows to ~1e-4
        theta = math.pi / 2 * (0.25 - 1 / (2 * math.pi))
        assert f1["interfaces/tip/rot"][-1, 0] == pytest.approx(theta, rel=1e-3)
    assert s2["field_steps"] == 2 and os.path.isfile(s2["field_file"])


def test_command_reports_bad_dt(tmp_path):
    proc = run_nomo(["reference", EXAMPLE, "-o", tmp_path / "x.h5", "--set", "analysis.dt=-0.001",
                     "--set", "mesh.size=0.05"], check=False)
    assert proc.returncode != 0
    assert "dt = -0.001: must be a finite number > 0" in proc.stderr + proc.stdout
