"""Error bounds shared by the multibody tests (beside tests/tolerances.py, which they build on).

* :func:`central_difference_bound`: the error of a central difference, from its step (truncation) and the
  size of the function's terms (round-off);
* :func:`newton_constraint_bound`, :func:`newton_velocity_bound`: how far a Newton-converged state of
  multibody.integrator.GeneralizedAlpha can be from its exact discrete value. The integrator stops when the
  configuration correction per DOF over its scale s_j (System._newton_scales: the largest body size for
  translations, 1 rad for rotations, a body-sized deformation for modes) is ≤ tol (default 1e-10), with its
  contraction estimate; the state is then within tol·s_j of the exact discrete solution, where g = 0, so a
  constraint row is within tol·Σ_j |G_ij| s_j of zero, and a velocity within γ/(βh)·tol·s_j of its discrete
  value (w = w_base + c_w ẇ and x = x_base + c_x ẇ: ∂w/∂x = c_w/c_x = γ/(βh)).
"""
from __future__ import annotations

import numpy as np

from multibody.integrator import generalized_alpha_parameters
from tests.tolerances import SAFETY, sum_bound

#: GeneralizedAlpha's default Newton tolerance (multibody/integrator.py), which the runs here use.
NEWTON_TOL = 1e-10


def central_difference_bound(f, s: float, scale: float, n: int = 32) -> float:
    """Bound on max_i |(f(s) − f(−s))/2s − f'(0)|_i for a smooth vector function f of one variable.

    Truncation s²/6·|f‴|: f‴ from the 4-point difference (f(2S) − 2f(S) + 2f(−S) − f(−2S))/2S³ at
    S = 100 s (its own truncation is O(S²) relative and its round-off ε·|f|/S³, both far below |f‴| here),
    times SAFETY for that estimate and the variation of f‴ over [−s, s]. Round-off: each evaluation is a
    chain of at most n operations on terms of magnitude ≤ ``scale`` (γ_n·scale; n = 32 covers the group update
    x ∘ exp(s δw), A(p), a marker position r + A(x + Φq) with six modes, a joint's dot products, a force
    element's sums), and the difference divides twice that by 2s.
    """
    S = 100.0 * s
    d3 = (f(2 * S) - 2 * f(S) + 2 * f(-S) - f(-2 * S)) / (2 * S ** 3)
    return SAFETY * s * s / 6.0 * float(np.abs(d3).max()) + sum_bound(n, scale) / s


def newton_constraint_bound(sys, xs, t: float = 0.0, tol: float = NEWTON_TOL) -> float:
    """tol · max_i Σ_j |G_ij| s_j over the configurations xs (the system's active joints): the largest |g| a
    Newton-converged state can have (module docstring)."""
    s = sys._newton_scales()
    return tol * max(float((np.abs(sys.constraints(t, x)[1]) @ s).max()) for x in xs)


def newton_velocity_bound(h: float, rho_inf: float, scale: float = 1.0, tol: float = NEWTON_TOL) -> float:
    """γ/(βh)·tol·scale: the velocity counterpart of a configuration within tol·scale of the discrete solution."""
    _, _, gamma, beta = generalized_alpha_parameters(rho_inf)
    return gamma / (beta * h) * tol * scale


def newton_acceleration_bound(h: float, rho_inf: float, scale: float = 1.0, tol: float = NEWTON_TOL) -> float:
    """tol·scale/c_x: the error of a Newton-converged ẇ (the unknown itself: x = x_base + c_x ẇ, c_x = h²β(1 −
    α_f)/(1 − α_m)); a multiplier or a reaction carries it times the inertia it accelerates."""
    am, af, _, beta = generalized_alpha_parameters(rho_inf)
    return tol * scale / (h * h * beta * (1.0 - af) / (1.0 - am))
