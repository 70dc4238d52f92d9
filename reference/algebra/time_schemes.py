"""Implicit time integration of M a + C v + f_int(u) = f(t): Newmark β-γ and
generalised-α (Chung & Hulbert 1993), coefficients and step formulas.

Pure numpy/PETSc, no DOLFINx: every formula works on numpy arrays and on
PETSc Vecs alike (:func:`lincomb`), so the same code advances a scalar
oscillator in a unit test and a finite-element state in
:mod:`reference.analyses.transient`.

The generalised-α equation of a step n → n+1 (Newmark: α_m = α_f = 0):

    (1−α_m) M a_{n+1} + α_m M a_n + (1−α_f) C v_{n+1} + α_f C v_n
        + (1−α_f) f_int(u_{n+1}) + α_f f_int(u_n) = (1−α_f) f_{n+1} + α_f f_n

with the Newmark relations, solved for a and v in terms of the unknown u_{n+1}:

    a_{n+1} = (u_{n+1} − u_n − Δt v_n) / (β Δt²) − (1/(2β) − 1) a_n
    v_{n+1} = v_n + Δt ((1−γ) a_n + γ a_{n+1})

The Jacobian of the step residual with respect to u_{n+1} is

    J = c_M M + c_C C + c_K K_T,   c_M = (1−α_m)/(β Δt²),  c_C = (1−α_f) γ/(β Δt),  c_K = 1−α_f

(:meth:`Scheme.jacobian_coefficients`). Chung–Hulbert with spectral radius
ρ∞ ∈ [0, 1] at ωΔt → ∞:

    α_m = (2ρ∞ − 1)/(ρ∞ + 1),  α_f = ρ∞/(ρ∞ + 1),  γ = ½ − α_m + α_f,  β = ¼ (1 − α_m + α_f)²

(second order, unconditionally stable, ρ∞ = 1 is the non-dissipative
trapezoidal rule). Closed forms used by the tests: the average-acceleration
rule (γ = ½, β = ¼) maps a continuous pole s of a mode to the discrete pole
s̃ = (2/Δt) artanh(s Δt/2) (it is the trapezoidal rule), so an undamped mode
of period T = 2π/ω is integrated with period T̃ = T · ωΔt / (2 arctan(ωΔt/2))
≈ T (1 + (ωΔt)²/12) and with no amplitude decay.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import InputError

__all__ = ["METHODS", "Scheme", "amplification_matrix", "lincomb", "newmark_period_ratio", "sdof_step",
           "spectral_radius", "trapezoidal_pole"]

METHODS = ("newmark", "generalized-alpha")


# ---------------------------------------------------------------- linear combinations
def lincomb(terms, out=None):
    """Σ c_i x_i for ``terms`` = [(c_i, x_i), ...] of numpy arrays or PETSc Vecs (same layout).

    PETSc: written into ``out`` (a Vec of the layout, overwritten) or into a new
    Vec; numpy: a new array (``out`` ignored unless given, then filled in place).
    """
    terms = [(float(c), x) for c, x in terms]
    first = terms[0][1]
    if isinstance(first, np.ndarray) or np.isscalar(first):
        value = sum(c * np.asarray(x, dtype=float) for c, x in terms)
        if out is not None:
            out[...] = value
            return out
        return value
    out = first.duplicate() if out is None else out
    out.zeroEntries()
    out.maxpy([c for c, _ in terms], [x for _, x in terms])
    return out


# ---------------------------------------------------------------- the scheme
@dataclass(frozen=True)
class Scheme:
    """A one-step generalised-α / Newmark scheme.

    method:   'newmark' or 'generalized-alpha'
    gamma, beta:        Newmark parameters (dimensionless)
    alpha_m, alpha_f:   generalised-α weights (0 for Newmark)
    rho_inf:            spectral radius at ωΔt → ∞ (None for a plain Newmark scheme)
    """

    method: str
    gamma: float
    beta: float
    alpha_m: float = 0.0
    alpha_f: float = 0.0
    rho_inf: float | None = None

    @classmethod
    def newmark(cls, gamma: float = 0.5, beta: float = 0.25) -> "Scheme":
        """Newmark β-γ; defaults: average acceleration (trapezoidal rule, no numerical damping)."""
        for name, value in (("gamma", gamma), ("beta", beta)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"Newmark {name} = {value!r}: must be a finite number "
                                 "(average acceleration: gamma = 0.5, beta = 0.25)")
        if not 0.5 <= gamma <= 1.0:
            raise InputError(f"Newmark gamma = {gamma!r}: must be in [0.5, 1] (gamma < 0.5 grows every mode; "
                             "0.5 is second order and non-dissipative)")
        if not 0.0 < beta <= 0.5:
            raise InputError(f"Newmark beta = {beta!r}: must be in (0, 0.5] (beta = 0, the explicit central "
                             "difference, is not an implicit scheme; beta >= gamma/2 is unconditionally stable)")
        return cls("newmark", float(gamma), float(beta))

    @classmethod
    def generalized_alpha(cls, rho_inf: float = 0.8) -> "Scheme":
        """Chung–Hulbert generalised-α with high-frequency spectral radius ``rho_inf`` in [0, 1]."""
        if isinstance(rho_inf, bool) or not isinstance(rho_inf, (int, float)) or not 0.0 <= rho_inf <= 1.0:
            raise InputError(f"rho_inf = {rho_inf!r}: must be a number in [0, 1] (1: no numerical damping, "
                             "0: the highest modes annihilated in one step; typical 0.8)")
        r = float(rho_inf)
        am = (2.0 * r - 1.0) / (r + 1.0)
        af = r / (r + 1.0)
        gamma = 0.5 - am + af
        beta = 0.25 * (1.0 - am + af) ** 2
        return cls("generalized-alpha", gamma, beta, am, af, r)

    # -------------------------------------------------------- coefficients
    def jacobian_coefficients(self, dt: float) -> tuple[float, float, float]:
        """(c_M, c_C, c_K): ∂R/∂u_{n+1} = c_M M + c_C C + c_K K_T (1/s², 1/s, 1)."""
        cm = (1.0 - self.alpha_m) / (self.beta * dt * dt)
        cc = (1.0 - self.alpha_f) * self.gamma / (self.beta * dt)
        return cm, cc, 1.0 - self.alpha_f

    # -------------------------------------------------------- step formulas
    def acceleration(self, u_new, u, v, a, dt: float, out=None):
        """a_{n+1} from the Newmark displacement relation (m/s²)."""
        b = self.beta
        return lincomb([(1.0 / (b * dt * dt), u_new), (-1.0 / (b * dt * dt), u), (-1.0 / (b * dt), v),
                        (-(0.5 / b - 1.0), a)], out)

    def velocity(self, v, a, a_new, dt: float, out=None):
        """v_{n+1} = v_n + Δt ((1−γ) a_n + γ a_{n+1}) (m/s)."""
        g = self.gamma
        return lincomb([(1.0, v), ((1.0 - g) * dt, a), (g * dt, a_new)], out)

    def predictor(self, u, v, a, dt: float, out=None):
        """u_{n+1} guess for constant acceleration: u_n + Δt v_n + ½Δt² a_n (m)."""
        return lincomb([(1.0, u), (dt, v), (0.5 * dt * dt, a)], out)

    def describe(self) -> str:
        """The scheme and its parameters in words, for logs and result summaries."""
        if self.method == "newmark":
            return f"Newmark (gamma = {self.gamma:g}, beta = {self.beta:g})"
        return (f"generalized-alpha (rho_inf = {self.rho_inf:g}: alpha_m = {self.alpha_m:.6g}, "
                f"alpha_f = {self.alpha_f:.6g}, gamma = {self.gamma:.6g}, beta = {self.beta:.6g})")

    def as_dict(self) -> dict:
        """The parameters as a plain dict (method, gamma, beta, alpha_m, alpha_f, rho_inf)."""
        return {"method": self.method, "gamma": self.gamma, "beta": self.beta, "alpha_m": self.alpha_m,
                "alpha_f": self.alpha_f, "rho_inf": self.rho_inf}


# ---------------------------------------------------------------- a single degree of freedom
def sdof_step(scheme: Scheme, omega: float, zeta: float, dt: float, state, force=(0.0, 0.0)):
    """One step of q'' + 2ζω q' + ω² q = f for one mode (unit modal mass).

    state = (q, q', q''); force = (f_n, f_{n+1}). Returns the new state. The
    same equations as the finite-element step, with M = 1, C = 2ζω, K = ω².
    """
    q, v, a = state
    cm, cc, ck = scheme.jacobian_coefficients(dt)
    am, af = scheme.alpha_m, scheme.alpha_f
    c, k = 2.0 * zeta * omega, omega * omega
    # R(q1) is linear in q1: R = J q1 + R(0)
    def residual(q1):
        a1 = scheme.acceleration(np.array(q1), np.array(q), np.array(v), np.array(a), dt)
        v1 = scheme.velocity(np.array(v), np.array(a), a1, dt)
        return ((1 - am) * a1 + am * a + c * ((1 - af) * v1 + af * v) + k * ((1 - af) * q1 + af * q)
                - ((1 - af) * force[1] + af * force[0]))
    J = cm + cc * c + ck * k
    q1 = -residual(0.0) / J
    a1 = float(scheme.acceleration(np.array(q1), np.array(q), np.array(v), np.array(a), dt))
    v1 = float(scheme.velocity(np.array(v), np.array(a), np.array(a1), dt))
    return float(q1), v1, a1


def amplification_matrix(scheme: Scheme, omega_dt: float, zeta: float = 0.0) -> np.ndarray:
    """3×3 map (q, Δt q', Δt² q'')_n → (…)_{n+1} of the free mode with ωΔt = ``omega_dt`` (dimensionless)."""
    dt = 1.0
    A = np.empty((3, 3))
    for j in range(3):
        e = np.eye(3)[j]
        A[:, j] = sdof_step(scheme, omega_dt, zeta, dt, (e[0], e[1], e[2]))
    return A


def spectral_radius(scheme: Scheme, omega_dt: float, zeta: float = 0.0) -> float:
    """Largest |eigenvalue| of :func:`amplification_matrix`: ≤ 1 for a stable step (dimensionless)."""
    return float(np.max(np.abs(np.linalg.eigvals(amplification_matrix(scheme, omega_dt, zeta)))))


def trapezoidal_pole(s: complex, dt: float) -> complex:
    """Discrete-time pole s̃ of the average-acceleration rule for the continuous pole s (1/s).

    z = (1 + sΔt/2)/(1 − sΔt/2) = exp(s̃Δt), s̃ = (2/Δt) artanh(sΔt/2).
    """
    return complex(2.0 / dt * np.arctanh(complex(s) * dt / 2.0))


def newmark_period_ratio(omega_dt: float, beta: float = 0.25) -> float:
    """T̃/T of an undamped mode integrated with Newmark γ = ½ and ``beta``.

    cos(ω̃Δt) = (1 − (½ − β)(ωΔt)²)/(1 + β(ωΔt)²); for β = ¼, T̃/T = ωΔt/(2 arctan(ωΔt/2)).
    """
    x = float(omega_dt)
    c = (1.0 - (0.5 - beta) * x * x) / (1.0 + beta * x * x)
    if not -1.0 <= c <= 1.0:
        raise InputError(f"omega*dt = {x!r} is beyond the stability limit of Newmark beta = {beta!r}")
    return x / math.acos(c)
