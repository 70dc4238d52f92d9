"""A flexible body in free rotation (no gravity, no damping, ρ∞ = 1): conservation and order of convergence.

Body: the lattice cantilever of tests/multibody/bodies.py (bars EA = 1e5 N)
with clamped-frame modes, so the frame is not the mean-axis frame and every coupling term
(C_t, C_r, the q-dependent inertia, Coriolis and centrifugal terms) is
active; it tumbles about a non-principal axis and vibrates. Floating freely,
its clamped modes (10, 18, 51, 61 Hz) couple with the frame into
free-body vibrations of 57, 103, 151 and 252 Hz (84 and 151 Hz with two
modes): these set the step sizes below.

* Energy and angular momentum are first integrals of the exact motion. The
  trapezoidal rule keeps them to O(h²) without drift; over 10⁴ steps of
  2e-4 s (four modes, ω_max h = 0.32) they must stay within 1e-4 relative.
  The rule conserves the quadratic invariants of the linear vibration
  exactly, so the energy error is that of the frame–vibration coupling: at
  most (ω_max h)²/12 = 8.5e-3 of the energy the vibration exchanges (the
  elastic energy's range, 2.8e-3 of E), 2.4e-5 of E (measured 6.4e-6, 2.6e-6
  at h = 1e-4); 1e-4 allows 4×. Linear momentum is conserved to O(h²) as
  well (the scheme enforces the equations at t_{n+1}, not a discrete
  momentum balance): 1e-5. For the two momenta no such estimate is derived
  here: their bounds (1e-4 and 1e-5) sit 6× and 2.5× above the measured
  1.6e-5 and 4e-6, and a drift (a missing gyroscopic or Coriolis term)
  would exceed them within the 2 s.
* The error against scipy solve_ivp (DOP853, rtol 1e-11; the solution
  agrees with rtol 1e-13 to 1e-12) of the same equations written as an ODE
  (quaternion kinematics ṗ = ½ p ⊗ (0, ω), ẇ = −M⁻¹(h + K q) from the
  system's M and h, which test_dynamics checks against particle kinetics)
  falls as h² once ω_max h ≪ 1: two modes, h = 1e-4 … 2.5e-5 s
  (ω_max h = 0.095 … 0.024); the rate fitted from three steps must lie in
  [1.8, 2.3]. The Newton tolerance (1e-12) keeps its own error below the
  smallest discretisation error. At h = 2.5e-5 the error is bounded by the
  phase error of the fastest mode (151 Hz, ω h = 0.024) applied to all of
  the modal amplitude: (ωh)²/12·ωT·|q|_max = 4.7e-5 × 19 × 9.4e-4 = 8.4e-7
  (measured 3.9e-7): bound 1e-6.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from multibody import GeneralizedAlpha, System, flexible_body
from multibody.rotations import quaternion_multiply, quaternion_to_matrix
from tests.multibody.bodies import cantilever_data

OMEGA0 = np.array([0.8, 2.5, 3.0])          # rad/s, inertial


def tumbling_body(n_modes: int = 4):
    body = flexible_body(cantilever_data(n_modes, EA=1e5), "beam")
    sys = System([body])
    sys.set_initial(body, position=(0.1, -0.2, 0.3), velocity=(0.05, 0.0, -0.02), angular_velocity=OMEGA0,
                    qdot=np.array([0.5, -0.3, 0.2, 0.1])[:n_modes])
    return sys


def test_energy_and_angular_momentum_over_ten_thousand_steps():
    sys = tumbling_body()
    integ = GeneralizedAlpha(sys, 2e-4, rho_inf=1.0, output_every=50, record_energy=True,
                             outputs={"L": lambda st: st.system.momentum(st)[1],
                                      "P": lambda st: st.system.momentum(st)[0]})
    res = integ.run(2.0)
    assert res.counters.steps == 10_000
    E = res.energy["total"]
    dE = np.abs(E - E[0]).max() / E[0]
    L = res.outputs["L"]
    dL = np.linalg.norm(L - L[0], axis=1).max() / np.linalg.norm(L[0])
    P = res.outputs["P"]
    dP = np.linalg.norm(P - P[0], axis=1).max() / np.linalg.norm(P[0])
    assert dE < 1e-4, f"energy drifts by {dE:.2e} (relative) over 1e4 steps"
    assert dL < 1e-4, f"angular momentum drifts by {dL:.2e} (relative) over 1e4 steps"
    assert dP < 1e-5, f"linear momentum changes by {dP:.2e}"
    # the body really deforms and exchanges energy between rotation and vibration
    assert np.abs(res.body("beam")["q"]).max() > 1e-3
    assert np.ptp(res.energy["elastic"]) > 1e-3 * E[0]


def _reference(sys, t_eval):
    """solve_ivp of the same equations as an ODE in (r, p, q, v, ω, q̇)."""
    sys.assemble()
    g = sys.groups[0]
    nx, nw = sys.n_x, sys.n_w
    res = np.zeros(nw)
    zero = np.zeros(nw)

    def rhs(_, y):
        x, w = y[:nx].copy(), y[nx:]
        x[3:7] /= np.linalg.norm(x[3:7])
        _, M = g.evaluate(x, w, zero, res)
        wd = -np.linalg.solve(M[0], res)
        xd = np.empty(nx)
        xd[0:3] = w[0:3]
        xd[3:7] = 0.5 * quaternion_multiply(x[3:7], np.concatenate([[0.0], w[3:6]]))
        xd[7:] = w[6:]
        return np.concatenate([xd, wd])

    y0 = np.concatenate([sys.x0, sys.w0])
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=t_eval)
    assert sol.success
    return sol.y[:nx].T


def _error(X, Xref):
    """max over the output times of the position (m), rotation angle (rad) and modal coordinate errors."""
    dr = np.abs(X[:, 0:3] - Xref[:, 0:3]).max()
    A, Aref = quaternion_to_matrix(X[:, 3:7]), quaternion_to_matrix(Xref[:, 3:7] / np.linalg.norm(
        Xref[:, 3:7], axis=1)[:, None])
    R = np.einsum("kji,kjl->kil", Aref, A)
    # rotation angle from the skew part (sin of the angle; arccos of the trace resolves only ~1e-8 rad)
    dth = np.linalg.norm(np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]]),
                         axis=0).max() / 2
    dq = np.abs(X[:, 7:] - Xref[:, 7:]).max()
    return max(dr, dth, dq)


def test_error_falls_at_second_order():
    hs = np.array([1e-4, 5e-5, 2.5e-5])
    T = 0.02
    t_out = np.linspace(0.0, T, 5)
    ref = _reference(tumbling_body(2), t_out)
    errs = []
    for h in hs:
        every = int(round(0.005 / h))
        res = GeneralizedAlpha(tumbling_body(2), h, rho_inf=1.0, output_every=every, tol=1e-12).run(T)
        # the output grid: the times t₀ + n·h differ from linspace's by a few ulps, an output step off by h
        assert np.allclose(res.t, t_out, rtol=0, atol=1e-6 * h)
        errs.append(_error(res.x, ref))
    p = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.8 < p < 2.3, f"observed order {p:.2f} (errors {errs})"
    assert errs[-1] < 1e-6, f"error {errs[-1]:.3g} at h = {hs[-1]:g} s"
