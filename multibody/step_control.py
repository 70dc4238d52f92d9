"""Step-size control for generalised-α: the local error estimate, its scales and the controller.

Estimate. Expanding the configuration increment of one step,
hΔ_n = h w_n + h²(½ − β) a_n + h²β a_{n+1}, with the algorithmic acceleration
a_n ≈ ẇ(t_n + δh), δ = α_m − α_f (= ½ − γ), against the exact
h w + h²/2 ẇ + h³/6 ẅ leaves the local error h³ (β + δ/2 − 1/6) ẅ. With
a_{n+1} − a_n ≈ h ẅ the estimate is

    e = h² c_e (a_{n+1} − a_n),      c_e = β − γ/2 + 1/12,

the difference between the corrected increment and the second-order
predictor h w_n + h²/2 a_n (up to the δ shift): c_e = 1/12 for the
trapezoidal rule (ρ∞ = 1), 0.086 at ρ∞ = 0.8 — Zienkiewicz & Xie's
(β − 1/6) for Newmark, shifted for the α-averaged acceleration. The velocity
update has the same order (γ + δ = ½), so the configuration error bounds
the step's accuracy. On the Lie group the increment lives in the tangent
space (v, ω, q̇ directions), where the same expansion holds.

Constraints. The configuration satisfies g = 0 after every step, so the
true local error lies along the constraint manifold; the part of
a_{n+1} − a_n of the form M⁻¹Gᵀμ is the scheme's oscillation of the
constraint forces (index 3: undamped at ρ∞ = 1, and it grows as h shrinks,
so an estimate that kept it would drive h to the floor). The difference is
therefore projected onto G δ = 0 along the iteration matrix's mass block
before it is measured: [M̃ Gᵀ; G 0][δ; μ] = [M̃ da; 0], solved with the
step's factorised iteration matrix (M̃ = M + c_w D + c_x K, one back
substitution).

Scales. Each component of e is divided by ``tol`` times its scale:
translations the largest body size (m), rotations 1 rad, and the modal
coordinates of a body the largest deformation that body has shown so far
(per body, the running maximum of |q_j| √(M_qq,jj / m), with a floor of
``modal_floor`` times its size), times √(m / M_qq,jj) — the error of the
elastic motion relative to the elastic motion itself, not to the body's
size (a panel's deformation is micrometres on metres). The error is the max
over the components; a step is accepted when it is at most 1.

Controller. The next step is h · clip(0.9 e^(−1/3), 0.2, 2) (the local
error is O(h³)), between ``dt_min`` and ``dt_max``; factors in [1, 1.25)
keep h (every change of h refactorises the iteration matrix); the step is
then cut so that equal steps land on the next output time (steps of 0.025 s
for a wanted 0.03 s in 0.1 s intervals: the size repeats and the matrix is
kept). A step size at which Newton failed caps the sizes that follow at
1/1.25 of it (the failure costs two iterations' worth of evaluations and
a halving); after CAP_HOLD accepted steps the cap is raised by 25 %, and
an event lifts it. A step that cannot meet the tolerance at ``dt_min`` is taken at
``dt_min`` and counted (``floor_steps``): the run never stalls, and the
count says where the tolerance was not met.
"""
from __future__ import annotations

import math

import numpy as np

from core.errors import InputError

SAFETY = 0.9            # the usual margin on the predicted optimal step
FACTOR_MIN, FACTOR_MAX = 0.2, 2.0
GROW_MIN = 1.25         # smallest growth worth a refactorisation
CAP_HOLD = 100          # accepted steps before a Newton-failure cap is raised by GROW_MIN


def error_constant(gamma: float, beta: float) -> float:
    """c_e of e = h² c_e (a_{n+1} − a_n) (module docstring)."""
    return beta - 0.5 * gamma + 1.0 / 12.0


class StepController:
    """Local error estimate and step sizes for GeneralizedAlpha (module docstring).

    tol: the local error tolerance (dimensionless, relative to the scales); dt: the first step (s) and the
    step after an event; output_dt: the interval the steps land on (s); dt_min, dt_max: floor and ceiling
    (s; defaults dt/1000 and output_dt); modal_floor: the smallest deformation scale, relative to the body
    size.
    """

    def __init__(self, tol, dt, output_dt, dt_min=None, dt_max=None, alpha_m=0.0, alpha_f=0.0, gamma=0.5,
                 beta=0.25, modal_floor: float = 1e-9):
        if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0.0 < tol < 1.0):
            raise InputError(f"integrator: local_error_tol = {tol!r}: give a positive tolerance below 1 on the "
                             "scaled local error (e.g. 1e-4), or None for the fixed step")
        dt_max = float(output_dt) if dt_max is None else dt_max
        dt_min = float(dt) * 1e-3 if dt_min is None else dt_min
        for name, v in (("dt_min", dt_min), ("dt_max", dt_max)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"integrator: {name} = {v!r}: give a positive step in s")
        if dt_min > dt_max:
            raise InputError(f"integrator: dt_min = {dt_min:g} s is above dt_max = {dt_max:g} s: make "
                             "dt_min <= dt <= dt_max")
        if dt_max > output_dt * (1 + 1e-9):
            raise InputError(f"integrator: dt_max = {dt_max:g} s is longer than the output interval "
                             f"{output_dt:g} s (the steps land on the output times): make dt_max <= {output_dt:g}")
        if not (dt_min * (1 - 1e-9) <= dt <= dt_max * (1 + 1e-9)):
            raise InputError(f"integrator: dt = {dt:g} s (the first step) is outside [dt_min, dt_max] = "
                             f"[{dt_min:g}, {dt_max:g}] s: choose dt between them")
        self.tol = float(tol)
        self.dt0 = float(dt)
        self.output_dt = float(output_dt)
        self.dt_min, self.dt_max = float(dt_min), float(dt_max)
        self.c_e = error_constant(gamma, beta)
        self.modal_floor = float(modal_floor)
        self._scaled = None
        self.reset_cap()

    # ------------------------------------------------------------ Newton-failure cap
    def reset_cap(self) -> None:
        """No cap on the step size (at the start and after an event)."""
        self.cap, self._cap_age = math.inf, 0

    def newton_failed(self, h: float) -> None:
        """Newton did not converge at step size h: cap the following sizes below it."""
        self.cap, self._cap_age = min(self.cap, h / GROW_MIN), 0

    # ------------------------------------------------------------ scales
    def start(self, system, x: np.ndarray) -> None:
        """Set the scales up for ``system`` (assembled) at the configuration x; resets the amplitudes."""
        self.system = system
        base = system._newton_scales()
        self.base = base
        self._amp = []                       # per group (nb,): running max of the relative deformation
        for g in system.groups:
            self._amp.append(np.full(g.nb, self.modal_floor))
        self._inv = np.empty_like(base)
        self.observe(x)

    def observe(self, x: np.ndarray) -> None:
        """Update the running deformation amplitudes with the accepted configuration x; refresh 1/(tol·scale)."""
        sys = self.system
        inv = self._inv
        inv[:] = 1.0 / (self.tol * self.base)
        for g, amp in zip(sys.groups, self._amp):
            if not g.m:
                continue
            q = g.x_blocks(x)[:, 7:]
            sq = g.w_blocks(self.base)[:, 6:]          # size·√(m/M_qq): |q|/sq is deformation/size
            np.maximum(amp, np.max(np.abs(q) / sq, axis=1), out=amp)
            g.w_blocks(inv)[:, 6:] /= amp[:, None]

    def error(self, h: float, da: np.ndarray) -> float:
        """The scaled local error (max norm) of a step of size h with a_{n+1} − a_n = da; <= 1 is accepted."""
        return float(np.max(np.abs(da) * self._inv, initial=0.0)) * h * h * abs(self.c_e)

    # ------------------------------------------------------------ sizes
    @staticmethod
    def factor(err: float) -> float:
        """The step-size factor for a scaled error err (O(h³) local error)."""
        if err <= 0.0:
            return FACTOR_MAX
        return min(FACTOR_MAX, max(FACTOR_MIN, SAFETY * err ** (-1.0 / 3.0)))

    def next_size(self, h: float, err: float) -> float:
        """The wanted size after an accepted step of h with scaled error err (growth below 25 % keeps h)."""
        f = self.factor(err)
        if 1.0 <= f < GROW_MIN:
            f = 1.0
        if self.cap < math.inf:
            self._cap_age += 1
            if self._cap_age >= CAP_HOLD:
                self.cap, self._cap_age = self.cap * GROW_MIN, 0
        return max(self.dt_min, min(self.dt_max, self.cap, h * f))

    def fit(self, h: float, remaining: float) -> float:
        """The step to take: h cut so that equal steps reach the next output time ``remaining`` s away."""
        if h >= remaining * (1.0 - 1e-9):
            return remaining
        n = math.ceil(remaining / h - 1e-9)
        return remaining / n
