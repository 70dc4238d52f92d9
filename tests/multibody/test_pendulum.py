"""Rigid pendulums in redundant coordinates (index 3) against closed forms and minimal-coordinate solve_ivp.

Bodies: uniform rods (mass m, length ℓ, I = mℓ²/12 about the centre, body x
along the rod, frame at the pivot end), revolute joints about y, gravity −z.
The angle φ of a rod is measured from the downward vertical: the rod
direction A e_x = (sin φ, 0, −cos φ).

References:
* small-amplitude period of the compound pendulum, T₀ = 2π √(2ℓ/3g), with the
  amplitude correction T = T₀ (1 + φ₀²/16 + 11φ₀⁴/3072);
* scipy solve_ivp (DOP853, rtol 1e-10, atol 1e-12) of the equations in
  minimal coordinates written here: φ'' = −(3g/2ℓ) sin φ, and the double
  pendulum's Lagrange equations.

Tolerances: the trapezoidal rule (ρ∞ = 1) has the period error (ωh)²/12
(1.2e-6 at h = 1e-3 for ω = √(3g/2ℓ) = 3.8 rad/s) and a global error O(h²):
the phase error over Ωt radians times the amplitude, (Ωh)²/12·Ωt·φ_max with
Ω the largest angular rate (each test gives its numbers); the rate is fitted
from three step sizes. The joints close to the Newton tolerance
(tests/multibody/bounds.py: tol·Σ_j |G_ij| s_j ~ 1e-10 m for these 1 m rods).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from multibody import GeneralizedAlpha, RevoluteJoint, System, rigid_body, rotation_about
from multibody.rotations import quaternion_to_matrix
from tests.multibody.bounds import newton_constraint_bound

G = 9.81


def rod(name, m, ell):
    return rigid_body(name, m, (ell / 2, 0, 0), np.diag([1e-6 * m * ell ** 2, m * ell ** 2 / 12, m * ell ** 2 / 12]),
                      markers={"a": (0, 0, 0), "b": (ell, 0, 0)})


def orientation(phi):
    """A with A e_x = (sin φ, 0, −cos φ): a rotation about y by π/2 − φ."""
    return rotation_about((0, 1, 0), np.pi / 2 - phi)


def angles(result, name):
    A = quaternion_to_matrix(result.body(name)["p"])
    d = A[:, :, 0]
    return np.arctan2(d[:, 0], -d[:, 2])


def pendulum(phi0, ell=1.0, m=1.0):
    r = rod("rod", m, ell)
    sys = System([r], gravity=(0, 0, -G))
    sys.add_joint(RevoluteJoint("pivot", sys.ground.marker("o"), r.marker("a"), axis=(0, 1, 0)))
    sys.set_initial(r, orientation=orientation(phi0))
    return sys


def fit_rate(h, err):
    p = np.polyfit(np.log(h), np.log(err), 1)[0]
    return float(p)


def test_small_amplitude_period():
    phi0, ell = 0.01, 1.0
    res = GeneralizedAlpha(pendulum(phi0, ell), 1e-3, rho_inf=1.0).run(6.0)
    phi = angles(res, "rod")
    t = res.t
    i = np.where((phi[:-1] > 0) & (phi[1:] <= 0))[0]                 # downward zero crossings
    tc = t[i] + phi[i] / (phi[i] - phi[i + 1]) * (t[i + 1] - t[i])
    T_num = np.mean(np.diff(tc))
    T0 = 2 * np.pi * np.sqrt(2 * ell / (3 * G))
    T_ref = T0 * (1 + phi0 ** 2 / 16 + 11 * phi0 ** 4 / 3072)
    rel = abs(T_num - T_ref) / T_ref
    # (ωh)²/12 = 1.2e-6; the linear interpolation of a crossing (where φ'' = 0) errs by O((ωh)³) of a step,
    # ~1e-10 s, and the next amplitude term, O(φ₀⁶), by 1e-12: 1e-5 allows 8× the phase error
    assert rel < 1e-5, f"period {T_num:.9f} s vs {T_ref:.9f} s (relative error {rel:.2e})"
    assert len(tc) >= 3


def _ivp_single(phi0, ell, t):
    k = 3 * G / (2 * ell)
    sol = solve_ivp(lambda _, y: [y[1], -k * np.sin(y[0])], (0, t[-1]), [phi0, 0.0], method="DOP853",
                    rtol=1e-10, atol=1e-12, t_eval=t)
    return sol.y[0]


def test_large_amplitude_against_solve_ivp_and_rate():
    phi0, ell = 1.0, 1.0
    hs = np.array([4e-3, 2e-3, 1e-3])
    errs, energies = [], []
    for h in hs:
        sys = pendulum(phi0, ell)
        res = GeneralizedAlpha(sys, h, rho_inf=1.0, record_energy=True).run(2.0)
        ref = _ivp_single(phi0, ell, res.t)
        errs.append(np.abs(angles(res, "rod") - ref).max())
        e = res.energy["total"]
        energies.append(np.abs(e - e[0]).max() / abs(e[0]))
        assert res.max_constraint <= newton_constraint_bound(sys, res.x)
    p = fit_rate(hs, errs)
    assert 1.8 < p < 2.3, f"observed order {p:.2f} (errors {errs})"
    # Ω = φ̇_max = 3.7 rad/s: (Ωh)²/12 = 1.1e-6 per radian over Ωt = 7.4 rad of the 1 rad swing: 8e-6 rad at
    # h = 1e-3 (measured 6e-6); 1e-4 allows 12×
    assert errs[-1] < 1e-4, f"max angle error {errs[-1]:.3g} rad at h = 1e-3"
    # energy: O((Ωh)²) without drift, (Ωh)²/12 = 1.8e-5 at h = 4e-3; 1e-4 allows 5×
    assert max(energies) < 1e-4, f"energy drift {energies}"


def double_pendulum(phi1, phi2, l1=1.0, m1=1.0, l2=0.8, m2=0.7):
    r1, r2 = rod("r1", m1, l1), rod("r2", m2, l2)
    sys = System([r1, r2], gravity=(0, 0, -G))
    sys.add_joint(RevoluteJoint("j1", sys.ground.marker("o"), r1.marker("a"), axis=(0, 1, 0)))
    sys.add_joint(RevoluteJoint("j2", r1.marker("b"), r2.marker("a"), axis=(0, 1, 0)))
    sys.set_initial(r1, orientation=orientation(phi1))
    sys.set_initial(r2, position=(l1 * np.sin(phi1), 0, -l1 * np.cos(phi1)), orientation=orientation(phi2))
    return sys


def _ivp_double(y0, t, l1=1.0, m1=1.0, l2=0.8, m2=0.7):
    a2 = l2 / 2
    I1, I2 = m1 * l1 ** 2 / 12, m2 * l2 ** 2 / 12

    def rhs(_, y):
        p1, p2, d1, d2 = y
        c = np.cos(p1 - p2)
        s = np.sin(p1 - p2)
        M = np.array([[m1 * l1 ** 2 / 4 + I1 + m2 * l1 ** 2, m2 * l1 * a2 * c],
                      [m2 * l1 * a2 * c, m2 * a2 ** 2 + I2]])
        f = -np.array([m2 * l1 * a2 * s * d2 ** 2 + (m1 * l1 / 2 + m2 * l1) * G * np.sin(p1),
                       -m2 * l1 * a2 * s * d1 ** 2 + m2 * a2 * G * np.sin(p2)])
        return [d1, d2, *np.linalg.solve(M, f)]

    sol = solve_ivp(rhs, (0, t[-1]), y0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t)
    return sol.y[0], sol.y[1]


def test_double_pendulum_against_solve_ivp():
    phi1, phi2 = 0.7, -0.4
    hs = np.array([4e-3, 2e-3, 1e-3])
    errs = []
    for h in hs:
        sys = double_pendulum(phi1, phi2)
        res = GeneralizedAlpha(sys, h, rho_inf=1.0).run(2.0)
        ref1, ref2 = _ivp_double([phi1, phi2, 0.0, 0.0], res.t)
        errs.append(max(np.abs(angles(res, "r1") - ref1).max(), np.abs(angles(res, "r2") - ref2).max()))
        assert res.max_constraint <= newton_constraint_bound(sys, res.x), f"max |g| = {res.max_constraint:.3g}"
    p = fit_rate(hs, errs)
    assert 1.8 < p < 2.3, f"observed order {p:.2f} (errors {errs})"
    # Ω = 8.6 rad/s (the second rod): (Ωh)²/12 = 6.2e-6 per radian over Ωt = 17 rad of ~0.7 rad swings:
    # 7e-5 rad at h = 1e-3 (measured 2e-5); 2e-4 allows 3×
    assert errs[-1] < 2e-4, f"max angle error {errs[-1]:.3g} rad at h = 1e-3"


@pytest.mark.parametrize("rho_inf", [0.0, 0.5, 0.9])
def test_dissipative_settings_stay_second_order(rho_inf):
    """ρ∞ < 1 (α_m ≠ α_f) keeps order 2 in the positions (Arnold & Brüls) on the pendulum."""
    hs = np.array([4e-3, 2e-3, 1e-3])
    errs = []
    for h in hs:
        res = GeneralizedAlpha(pendulum(1.0), h, rho_inf=rho_inf).run(1.0)
        errs.append(np.abs(angles(res, "rod") - _ivp_single(1.0, 1.0, res.t)).max())
    p = fit_rate(hs, errs)
    assert 1.8 < p < 2.4, f"rho_inf = {rho_inf}: observed order {p:.2f} (errors {errs})"
