"""Lie-group generalised-α for the index-3 equations of a System, fixed or error-controlled step, modified Newton.

The method (Arnold & Brüls 2007; Brüls, Cardona & Arnold 2012) on the group
R³ × SO(3) × Rᵐ of every body, with ρ∞ in [0, 1]:

    α_m = (2ρ∞ − 1)/(ρ∞ + 1),  α_f = ρ∞/(ρ∞ + 1),  γ = ½ + α_f − α_m,  β = ¼ (γ + ½)²

    (1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) ẇ_{n+1} + α_f ẇ_n
    w_{n+1} = w_n + h (1 − γ) a_n + h γ a_{n+1}
    x_{n+1} = x_n ∘ exp(h Δ_n),   Δ_n = w_n + h (½ − β) a_n + h β a_{n+1}

(r + hΔ_v, p ⊗ exp(hΔ_ω), q + hΔ_q), with the equations of motion and
g(x_{n+1}, t_{n+1}) = 0 at t_{n+1}. Second order; ρ∞ = 1 is the
non-dissipative trapezoidal rule (energy of unforced undamped systems is
conserved to O(h²) without drift), ρ∞ < 1 damps the highest frequencies.

Newton unknowns ẇ_{n+1}, λ_{n+1}. With c_a = (1 − α_f)/(1 − α_m),
c_w = hγc_a = ∂w/∂ẇ and c_x = h²βc_a = ∂x/∂ẇ the iteration matrix is

    S = [ M + c_w (D + C_f) + c_x (K + K_geo + K_f)   Gᵀ ]      rows of g scaled by 1/c_x
        [ G                                           0  ]

(tangent operator of the rotation taken as I; gyroscopic, centrifugal and
λ-derivative terms left out: they are O(h ω) and O(h² λ ∂G) relative to M).
S is assembled from the blocks the residual evaluation computes anyway (no
finite differences), factorised by dense LU (LAPACK getrf; the Newton
system of a chain of tens of bodies is a few hundred unknowns, where dense
LU beats sparse in Python), and kept across iterations and steps (modified
Newton). It is refreshed when a step's contraction exceeds
``refresh_contraction``, when the step size changes, after events, and when
an iteration fails to converge with the old matrix; if it fails with a
fresh one the step is rejected and halved.

Convergence: the correction of the configuration, c_x δẇ, per DOF divided
by its scale (the largest body size for translations, 1 rad, the modal
amplitude of a body-sized deformation: System._newton_scales), in the max
norm, with the contraction estimate θ/(1 − θ) ‖δ‖ ≤ ``tol``.

Error-controlled steps (``local_error_tol`` given; multibody/step_control.py):
the local error of the configuration increment is estimated from the
difference of the corrected increment and a second-order predictor,
e = h² c_e (a_{n+1} − a_n) with c_e = β − γ/2 + 1/12 (the h³ term of the
increment's Taylor expansion, a_n being the acceleration at
t_n + (α_m − α_f) h; c_e = 1/12 for the trapezoidal rule ρ∞ = 1, as in
Zienkiewicz & Xie's estimate for Newmark), scaled per DOF (step_control.
error_scales) and measured in the max norm against the tolerance. A step
with a scaled error above 1 is rejected; the next size is
h · clip(0.9 e^(−1/3), 0.2, 2) between ``dt_min`` and ``dt_max``, grown
only by 25 % or more (each change of h costs a factorisation), and cut so
that equal steps land on the output times.
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.linalg import lapack

from core.errors import ConvergenceError, InputError, NumericalError
from multibody.events import locate
from multibody.monitor import ValidityMonitor
from multibody.result import Counters, SimulationResult
from multibody.state import State
from multibody.step_control import StepController

# Contraction of a fresh matrix's iteration above which it is rebuilt at the current iterate (full Newton).
FULL_NEWTON_CONTRACTION = 0.25
# A kept matrix is refreshed when its contraction exceeds twice that of a fresh one, at most this.
REFRESH_CAP = 0.3
# Factorised iteration matrices kept for the last step sizes (error control returns to output_dt / n).
MATRICES_KEPT = 4


def generalized_alpha_parameters(rho_inf: float) -> tuple[float, float, float, float]:
    """(α_m, α_f, γ, β) of Chung & Hulbert's generalised-α for spectral radius ρ∞ at ωh → ∞."""
    am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0)
    af = rho_inf / (rho_inf + 1.0)
    gamma = 0.5 + af - am
    beta = 0.25 * (gamma + 0.5) ** 2
    return am, af, gamma, beta


class GeneralizedAlpha:
    """Integrator of a System (see the module docstring).

    dt (s); rho_inf in [0, 1]; tol: Newton tolerance (relative to the scales above); max_iterations per
    attempt; refresh_contraction: a step whose contraction θ exceeds it refreshes the matrix for the next;
    max_halvings: how often a failed step may be halved; monitor: a ValidityMonitor, "default" (one with its
    default limits, checking every 10 steps) or None (off); outputs:
    {name: function(state) -> array}; output_every: record every N steps (and the last); record_energy:
    energy history (system.energy) at the output steps; max_initial_gap: the largest joint gap (m) of the
    initial configuration that is closed by projection (default 5 % of the largest body size; beyond it:
    InputError).

    Error control (module docstring): local_error_tol (dimensionless, on the scaled local error of the
    configuration; None: the fixed step dt) makes dt the first step and the step after every event;
    dt_min, dt_max (s) bound the step (defaults dt/1000 and the output interval dt · output_every); the
    outputs are then recorded every dt · output_every seconds, exactly on those times.
    """

    def __init__(self, system, dt: float, rho_inf: float = 0.9, *, tol: float = 1e-10, max_iterations: int = 8,
                 refresh_contraction: float = 0.02, max_halvings: int = 8, monitor="default",
                 outputs: dict | None = None,
                 output_every: int = 1, record_energy: bool = False, max_initial_gap: float | None = None,
                 local_error_tol: float | None = None, dt_min: float | None = None, dt_max: float | None = None):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"integrator: dt = {dt!r}: give a positive step in s (e.g. 1e-3)")
        if not (isinstance(rho_inf, (int, float)) and 0.0 <= rho_inf <= 1.0):
            raise InputError(f"integrator: rho_inf = {rho_inf!r}: must lie in [0, 1] (1: no numerical damping)")
        if not (tol > 0):
            raise InputError(f"integrator: tol = {tol!r}: must be positive (e.g. 1e-10)")
        if not (isinstance(output_every, int) and output_every >= 1):
            raise InputError(f"integrator: output_every = {output_every!r}: give a whole number >= 1")
        self.system = system
        self.dt = float(dt)
        self.rho_inf = float(rho_inf)
        self.alpha_m, self.alpha_f, self.gamma, self.beta = generalized_alpha_parameters(self.rho_inf)
        self.tol = float(tol)
        self.max_iterations = int(max_iterations)
        self.refresh_contraction = float(refresh_contraction)
        self.max_halvings = int(max_halvings)
        if isinstance(monitor, str):
            if monitor != "default":
                raise InputError(f"integrator: monitor = {monitor!r}: give a ValidityMonitor, \"default\" or None")
            monitor = ValidityMonitor()
        self.monitor = monitor
        self.outputs = dict(outputs or {})
        self.output_every = output_every
        self.record_energy = bool(record_energy)
        self.max_initial_gap = max_initial_gap
        self.control = None
        if local_error_tol is not None:
            self.control = StepController(local_error_tol, self.dt, self.dt * output_every, dt_min, dt_max,
                                          self.alpha_m, self.alpha_f, self.gamma, self.beta)
        self.counters = Counters()
        self._lu = None
        self._lus: dict = {}
        self._theta_fresh = 0.0
        self._refresh = True
        self.newton_constraint = 0.0

    # ================================================================ set-up
    def initialize(self, t0: float = 0.0) -> None:
        """Assemble the system, close the joints, consistent accelerations at t0."""
        sys = self.system
        if not sys.assembled:
            sys.assemble()
        self.t = float(t0)
        x, w = sys.x0.copy(), sys.w0.copy()
        gap_limit = (0.05 * sys.length_scale) if self.max_initial_gap is None else self.max_initial_gap
        g0, _ = sys.constraints(self.t, x, with_jacobian=False)
        self.initial_gap = float(np.abs(g0).max(initial=0.0))
        if self.initial_gap > gap_limit:
            worst = sys._worst_joint(g0)
            raise InputError(f"initial configuration: joint '{worst}' is open by {self.initial_gap:.3g} (max |g|; "
                             f"limit {gap_limit:.3g} m): place the bodies so that its markers coincide and its axes "
                             "agree, or raise max_initial_gap to let the projection close it")
        x, w, _ = sys.project(self.t, x, w)
        self.x, self.w = x, w
        sys.initialise_forces(State(sys, self.t, x, w))
        self.wd, self.lam = sys.consistent_accelerations(self.t, x, w)
        self.a = self.wd.copy()
        self._allocate()
        self._refresh = True
        self._last = None
        self._t0, self._n = self.t, 0
        self.counters = Counters()
        self.events = []
        self.phases = []
        self._trial = False
        self._open_phase()
        self.newton_constraint = 0.0
        if self.control is not None:
            self.control.start(sys, self.x)
        state = self.accepted_state()
        self._event_values = [float(e.function(self.t, state)) for e in sys.events]

    def _allocate(self) -> None:
        sys = self.system
        nw, nc = sys.n_w, sys.n_c
        self._res = np.zeros(nw + nc)
        self._G = np.zeros((nc, nw))
        self._S = np.zeros((nw + nc, nw + nc))
        self._xbuf = np.empty(sys.n_x)
        self._state = State(sys, self.t, self.x, self.w, self.wd, self.lam)
        self._scales = sys._newton_scales()
        self._blocks = []
        for g in sys.groups:
            base = g.w_slice.start + np.arange(g.nb)[:, None] * g.n + np.arange(g.n)[None, :]
            KD = None
            if g.m:
                KD = np.zeros((g.nb, g.n, g.n)), np.zeros((g.nb, g.n, g.n))
                KD[0][:, 6:, 6:] = g.K
                if g.damped:
                    KD[1][:, 6:, 6:] = g.D
            self._blocks.append((base[:, :, None], base[:, None, :], KD))
        self._lu = None
        self._lus = {}

    # ================================================================ one step
    def _iteration_matrix(self, t, state, M_list, kgeo, cw, cx) -> None:
        sys = self.system
        nw = sys.n_w
        S = self._S
        S[:] = 0.0
        for (ri, ci, KD), M in zip(self._blocks, M_list):
            blk = M.copy()
            if KD is not None:
                blk += cx * KD[0] + cw * KD[1]
            S[ri, ci] = blk
        for name, Kg in kgeo.items():
            _, ws = sys.body_slices(name)
            S[ws.start + 6: ws.stop, ws.start + 6: ws.stop] += cx * Kg
        for f in sys.forces:
            jac = getattr(f, "jacobian", None)
            if jac is not None:
                KC = jac(t, state)
                if KC is not None:
                    S[:nw, :nw] += cx * KC[0] + cw * KC[1]
        S[:nw, nw:] = self._G.T
        S[nw:, :nw] = self._G
        lu, piv, info = lapack.dgetrf(S)
        self.counters.jacobian_evaluations += 1
        self.counters.factorizations += 1
        if info > 0:
            raise NumericalError(f"t = {t:.6g} s: the Newton iteration matrix is singular (pivot {info} of "
                                 f"{S.shape[0]}): redundant joints (e.g. two hinges on one line: make one spherical) "
                                 "or a body without mass or inertia")
        self._lu, self._piv, self._Mt = lu, piv, S[:nw, :nw].copy()

    def _newton(self, h: float, fresh: bool):
        """One attempt at a step of size h from the current state; the new (x, w, ẇ, a, λ, θ) or None."""
        sys = self.system
        nw = sys.n_w
        am, af, ga, be = self.alpha_m, self.alpha_f, self.gamma, self.beta
        ca = (1.0 - af) / (1.0 - am)
        base_a = (af * self.wd - am * self.a) / (1.0 - am)
        cw, cx = h * ga * ca, h * h * be * ca
        w_base = self.w + h * (1.0 - ga) * self.a + h * ga * base_a
        d_base = h * self.w + h * h * (0.5 - be) * self.a + h * h * be * base_a
        t1 = self.t + h
        # predictor: linear extrapolation of ẇ and λ over the last step (constant after a restart)
        if self._last is not None and abs(self._last[0] - h) <= 1e-8 * h:
            wd = 2.0 * self.wd - self._last[1]
            lam = 2.0 * self.lam - self._last[2]
        else:
            wd = self.wd.copy()
            lam = self.lam.copy()
        res, G = self._res, self._G
        scales = self._scales
        err_prev = None
        theta_max = 0.0
        c = self.counters
        gmax = 0.0
        rebuild = False
        for k in range(self.max_iterations):
            x = sys.advance(self.x, d_base + cx * wd, out=self._xbuf)
            w = w_base + cw * wd
            state, M_list, kgeo = sys.evaluate(t1, x, w, wd, lam, res, G, state=self._state)
            c.residual_evaluations += 1
            if sys.n_c:
                rc = res[nw:]
                gmax = float(np.abs(rc).max())
                rc /= cx
            if (fresh and k == 0) or rebuild:
                self._iteration_matrix(t1, state, M_list, kgeo, cw, cx)
                self._keep_matrix(h)
                rebuild = False
            delta, info = lapack.dgetrs(self._lu, self._piv, res)
            c.newton_iterations += 1
            wd -= delta[:nw]
            lam -= delta[nw:]
            err = float(np.max(np.abs(delta[:nw]) * cx / scales))
            if not math.isfinite(err):
                return None
            if k == 0:
                # without a contraction measured on this iterate, only a first correction below the
                # tolerance is accepted (the next one would be smaller still for any convergent iteration)
                done = err <= self.tol
            else:
                theta = err / err_prev if err_prev > 0 else 0.0
                theta_max = max(theta_max, theta)
                if fresh and theta > FULL_NEWTON_CONTRACTION:
                    # strongly nonlinear (model C's elastic terms, large steps): the matrix of this step's
                    # first iterate contracts too slowly, so rebuild it at the current iterate (full Newton)
                    rebuild = True
                    err_prev = err
                    continue
                if theta >= 1.0:
                    return None
                # the correction itself below tol and its contraction estimate too: a max-norm θ can
                # miss a slowly contracting component that was small at first (seen with aged matrices)
                done = err <= self.tol and err * theta / (1.0 - theta) <= self.tol
            if done:
                x = sys.advance(self.x, d_base + cx * wd)
                w = w_base + cw * wd
                a = base_a + ca * wd
                self.newton_constraint = max(self.newton_constraint, gmax)
                return x, w, wd, a, lam, theta_max
            err_prev = err
        return None

    @staticmethod
    def _size_key(h: float) -> int:
        """Step sizes within a relative 1e-8 of each other share a matrix (a round-off difference is not
        another size)."""
        return round(math.log(h) * 1e8)

    def _keep_matrix(self, h: float) -> None:
        """Keep the factorised matrix just built for steps of size h (the last MATRICES_KEPT sizes)."""
        lus = self._lus
        lus.pop(self._size_key(h), None)
        if len(lus) >= MATRICES_KEPT:
            lus.pop(next(iter(lus)))
        lus[self._size_key(h)] = (self._lu, self._piv, self._Mt)

    def _step(self, h: float) -> bool:
        """Take one step of size h (refreshing the matrix once if needed); True if accepted.

        The factorised matrices of the last few step sizes are kept (error-controlled steps come back to
        the same sizes: output_dt / n): a size met again reuses its matrix, unless a refresh is due.
        """
        if self._refresh:
            self._lus.clear()
        hit = self._lus.get(self._size_key(h))
        fresh = hit is None
        if hit is not None:
            self._lu, self._piv, self._Mt = hit
        out = self._newton(h, fresh)
        if out is None and not fresh:
            fresh = True
            out = self._newton(h, True)
        if out is None:
            self._refresh = True
            return False
        self._prev = (self.t, self.x, self.w, self.wd, self.a, self.lam)
        self._prev_last = self._last
        self._last = (h, self.wd, self.lam)
        self.x, self.w, self.wd, self.a, self.lam, theta = out
        self.t = self.t + h
        # Refresh when the kept matrix contracts clearly worse than a fresh one did: a fresh matrix itself
        # contracts by θ ~ 0.1 where the neglected terms (gyroscopic, λ ∂G/∂x) matter, so a fixed
        # threshold below that would refactorise every step for nothing.
        if fresh:
            self._theta_fresh = theta
        self._refresh = theta > max(self.refresh_contraction, min(REFRESH_CAP, 2.0 * self._theta_fresh))
        self.counters.steps += 1
        if not self._trial:
            self._record_size(h)
        return True

    def _record_size(self, h: float) -> None:
        c = self.counters
        c.min_step, c.max_step = min(c.min_step, h), max(c.max_step, h)
        self._phase_h = min(self._phase_h[0], h), max(self._phase_h[1], h)

    def _open_phase(self) -> None:
        self._phase = (self.t, self.counters.snapshot())
        self._phase_h = (math.inf, 0.0)

    def _close_phase(self, ended_by: str | None) -> None:
        """Append the steps since the last event (or the start) to self.phases; start the next phase."""
        t_start, before = self._phase
        now = self.counters.snapshot()
        d = {"start": t_start, "end": self.t, "ended_by": ended_by}
        for k in ("steps", "error_rejections", "rejected_steps", "floor_steps", "newton_iterations",
                  "factorizations"):
            d[k] = now[k] - before[k]
        d["min_step"] = self._phase_h[0] if math.isfinite(self._phase_h[0]) else None
        d["max_step"] = self._phase_h[1] if self._phase_h[1] > 0 else None
        self.phases.append(d)
        self._open_phase()

    def _restore(self, prev) -> None:
        self.t, self.x, self.w, self.wd, self.a, self.lam = prev
        self._last = self._prev_last

    def accepted_state(self) -> State:
        """A State of the current (last accepted) t, x, w, ẇ and λ; it shares the integrator's arrays.

        One State per accepted step: the angle memory, the events, the monitor and the outputs read the same
        kinematics (an accepted step, a restore or an event's action replaces the arrays, and so the State)."""
        key = (self.t, id(self.x), id(self.w), id(self.wd), id(self.lam))
        held = getattr(self, "_accepted", None)
        if held is not None and held[0] == key and held[2] is self.system.active_joints:
            return held[1]
        st = State(self.system, self.t, self.x, self.w, self.wd, self.lam)
        self._accepted = (key, st, self.system.active_joints)
        return st

    # ================================================================ events
    def _check_events(self, values: list) -> tuple[list, bool]:
        """After an accepted step: locate the earliest crossing, act; returns (new event values, stop)."""
        sys = self.system
        if not sys.events:
            return values, False
        state = self.accepted_state()
        new = [float(e.function(self.t, state)) for e in sys.events]
        crossed = [i for i, e in enumerate(sys.events) if e.crossed(values[i], new[i])]
        if not crossed:
            return new, False
        prev = self._prev
        h = self.t - prev[0]
        located = []
        for i in crossed:
            ev = sys.events[i]

            def f(tau, ev=ev):
                self._restore(prev)
                self._trial = True
                try:
                    ok = self._step(tau)
                finally:
                    self._trial = False
                if not ok:
                    raise ConvergenceError(f"event '{ev.name}': the step of {tau:.3g} s from t = {prev[0]:.6g} s "
                                           "failed while locating it")
                self.counters.event_trials += 1
                self.counters.steps -= 1
                return float(ev.function(self.t, self.accepted_state()))

            tau, _ = locate(f, values[i], new[i], h, ev.time_tolerance)
            located.append((tau, i))
        tau, i = min(located)
        self._restore(prev)
        if not self._step(tau):
            raise ConvergenceError(f"event '{sys.events[i].name}': the step to the event failed")
        # every event located within its time tolerance of the earliest happens now, in the order located
        # (two latches reached at the same instant both engage; acting on the first alone lost the other,
        # whose crossing lay behind the new start)
        due = [j for tau_j, j in sorted(located) if tau_j <= tau + sys.events[j].time_tolerance]
        state = self.accepted_state()
        for j in due:
            self.events.append((self.t, sys.events[j].name))
        self._close_phase(", ".join(sys.events[j].name for j in due))
        stop = False
        for j in due:
            ev = sys.events[j]
            stop = ev.terminal or stop
            if ev.action is not None:
                stop = (ev.action(self.t, state, sys) == "stop") or stop
        changed = sys.refresh_constraints()
        if changed or any(sys.events[j].impact for j in due):
            x, w, _ = sys.project(self.t, self.x, self.w)
            self.x, self.w = x, w
        if changed:
            self._allocate()
        self.wd, self.lam = sys.consistent_accelerations(self.t, self.x, self.w)
        self.a = self.wd.copy()
        self._refresh = True
        self._last = None
        state = self.accepted_state()
        return [float(e.function(self.t, state)) for e in sys.events], stop

    # ================================================================ run
    def run(self, t_end: float, t0: float = 0.0, progress=None) -> SimulationResult:
        """Integrate from t0 to t_end (rounded up to whole steps); the SimulationResult.

        progress: optional ``progress(t, n, n_steps)`` called after every step (cheap: it decides itself when
        to print).
        """
        if not (t_end > t0):
            raise InputError(f"run: t_end = {t_end!r} must be after t0 = {t0!r}")
        wall = time.perf_counter()
        self.initialize(t0)
        sys = self.system
        rec = _Recorder(self)
        rec.record(self.accepted_state())
        monitor_every = self.monitor.every if self.monitor is not None else 0
        if self.control is not None:
            return self._run_controlled(t_end, t0, rec, progress, monitor_every, wall)
        n_steps = int(math.ceil((t_end - t0) / self.dt - 1e-9))
        success, message = True, f"reached t = {t0 + n_steps * self.dt:.6g} s"
        try:
            for n in range(1, n_steps + 1):
                go_on = self.step()
                if monitor_every and n % monitor_every == 0:
                    self.monitor.check(self.accepted_state(), sys)
                if n % self.output_every == 0 or n == n_steps or not go_on:
                    rec.record(self.accepted_state())
                if progress is not None:
                    progress(self.t, n, n_steps)
                if not go_on:
                    message = f"stopped by event '{self.events[-1][1]}' at t = {self.t:.6g} s"
                    break
        except (ConvergenceError, NumericalError) as exc:
            success, message = False, str(exc)
            rec.record(self.accepted_state())
        return self._finish(rec, success, message, wall)

    def _finish(self, rec, success: bool, message: str, wall: float) -> SimulationResult:
        self._close_phase(None)
        result = rec.result(success, message)
        result.wall_time = time.perf_counter() - wall
        if not success:
            err = ConvergenceError(message)
            err.result = result            # the histories up to the failure
            raise err
        return result

    # ================================================================ error-controlled run
    def _run_controlled(self, t_end, t0, rec, progress, monitor_every, wall) -> SimulationResult:
        """run() with error-controlled steps landing on the output times t0 + k · output_dt."""
        sys = self.system
        ctl = self.control
        n_out = int(math.ceil((t_end - t0) / ctl.output_dt - 1e-9))
        success, message = True, f"reached t = {t0 + n_out * ctl.output_dt:.6g} s"
        h = ctl.dt0
        n = 0
        try:
            for k in range(1, n_out + 1):
                t_target = t0 + k * ctl.output_dt
                go_on = True
                while self.t < t_target - 1e-9 * ctl.output_dt:
                    h = self._controlled_step(h, t_target)
                    n += 1
                    if sys._tracked_angles:
                        sys.update_angle_memory(self.accepted_state())
                    n_events = len(self.events)
                    self._event_values, stop = self._check_events(self._event_values)
                    if len(self.events) > n_events:
                        h = min(h, ctl.dt0)          # restart after an event as at the start
                        ctl.reset_cap()
                    if monitor_every and n % monitor_every == 0:
                        self.monitor.check(self.accepted_state(), sys)
                    if stop:
                        go_on = False
                        break
                rec.record(self.accepted_state())
                if progress is not None:
                    progress(self.t, k, n_out)
                if not go_on:
                    message = f"stopped by event '{self.events[-1][1]}' at t = {self.t:.6g} s"
                    break
        except (ConvergenceError, NumericalError) as exc:
            success, message = False, str(exc)
            rec.record(self.accepted_state())
        return self._finish(rec, success, message, wall)

    def _tangential(self, da: np.ndarray) -> np.ndarray:
        """da without its constraint-force part M̃⁻¹Gᵀμ: the δ with G δ = 0 of [M̃ Gᵀ; G 0][δ; μ] = [M̃ da; 0]
        (the factorised iteration matrix of the step; step_control's module docstring)."""
        nw = self.system.n_w
        if not self.system.n_c:
            return da
        rhs = np.zeros(self._S.shape[0])
        rhs[:nw] = self._Mt @ da                 # the mass block of the matrix the step used
        sol, _ = lapack.dgetrs(self._lu, self._piv, rhs)
        return sol[:nw]

    def _controlled_step(self, h_want: float, t_target: float) -> float:
        """One accepted step towards t_target (rejecting as needed); the wanted size of the next step."""
        ctl = self.control
        c = self.counters
        h = ctl.fit(h_want, t_target - self.t)
        halvings = 0
        while True:
            self._trial = True          # sizes recorded on acceptance only
            try:
                ok = self._step(h)
            finally:
                self._trial = False
            if not ok:
                c.rejected_steps += 1
                halvings += 1
                ctl.newton_failed(h)
                if halvings > self.max_halvings or h <= ctl.dt_min * (1 + 1e-9):
                    raise ConvergenceError(
                        f"t = {self.t:.6g} s: Newton did not converge at h = {h:.3g} s (step halved "
                        f"{halvings - 1} times, floor dt_min = {ctl.dt_min:g} s, tol {self.tol:g}); lower dt_min, "
                        "check for a singular configuration or a force element without its jacobian")
                h = ctl.fit(max(ctl.dt_min, 0.5 * h), t_target - self.t)
                continue
            err = ctl.error(h, self._tangential(self.a - self._prev[4]))
            if err <= 1.0:
                break
            if h <= ctl.dt_min * (1 + 1e-9):
                c.floor_steps += 1          # the tolerance is not met at the floor: go on, and say so
                break
            self._restore(self._prev)
            c.steps -= 1
            c.error_rejections += 1
            h = ctl.fit(max(ctl.dt_min, h * ctl.factor(err)), t_target - self.t)
        self._record_size(h)
        ctl.observe(self.x)
        return ctl.next_size(h, err)

    def step(self) -> bool:
        """Advance one step of dt on the grid t0 + n dt (after initialize or run).

        A step whose Newton iteration fails is taken in halved sub-steps; events are located and acted on
        inside. Returns False when a terminal event stopped the motion. The state is accepted_state().
        """
        sys = self.system
        self._n += 1
        t_target = self._t0 + self._n * self.dt
        h_try = t_target - self.t
        halvings = 0
        while self.t < t_target - 1e-9 * self.dt:
            h = min(h_try, t_target - self.t)
            if not self._step(h):
                self.counters.rejected_steps += 1
                halvings += 1
                if halvings > self.max_halvings:
                    raise ConvergenceError(
                        f"t = {self.t:.6g} s: Newton did not converge even with the step halved "
                        f"{self.max_halvings} times (h = {h:.3g} s, tol {self.tol:g}); reduce dt, check "
                        "for a singular configuration or a force element without its jacobian")
                h_try = 0.5 * h
                continue
            if sys._tracked_angles:
                sys.update_angle_memory(self.accepted_state())
            self._event_values, stop = self._check_events(self._event_values)
            # after a halved sub-step, grow back by doubling (retrying the whole rest at once can fail again);
            # only consecutive failures count towards max_halvings
            h_try = t_target - self.t if halvings == 0 else min(2.0 * h, t_target - self.t)
            halvings = 0 if halvings == 0 else max(halvings - 1, 0)
            if stop:
                return False
        return True


class _Recorder:
    """Histories at the output steps and the constraint checks there."""

    def __init__(self, integ: GeneralizedAlpha):
        self.integ = integ
        self.t, self.x, self.w, self.lam = [], [], [], []
        self.outputs = {k: [] for k in integ.outputs}
        self.energy: dict = {}
        self.max_g = 0.0
        self.max_gw = 0.0

    def record(self, state: State) -> None:
        if self.t and self.t[-1] == state.t:
            return
        sys = self.integ.system
        self.t.append(state.t)
        self.x.append(state.x.copy())
        self.w.append(state.w.copy())
        self.lam.append(state.lam.copy())
        for k, f in self.integ.outputs.items():
            self.outputs[k].append(np.asarray(f(state), dtype=float))
        if self.integ.record_energy:
            for k, v in sys.energy(state).items():
                self.energy.setdefault(k, []).append(v)
        if sys.n_c:
            kin = state.kinematics()
            g, G = sys.constraints(state.t, state.x, kinematics=kin)
            gw = G @ state.w
            if any(getattr(j, "rheonomic", False) for j in sys.active_joints):
                gw += sys._constraint_rate(state.t, state.x, kinematics=kin)
            self.max_g = max(self.max_g, float(np.abs(g).max()))
            self.max_gw = max(self.max_gw, float(np.abs(gw).max()))

    def result(self, success: bool, message: str) -> SimulationResult:
        integ = self.integ
        sys = integ.system
        layout = {b.name: sys.body_slices(b) for b in sys.bodies}
        mon = integ.monitor
        return SimulationResult(
            t=np.array(self.t), x=np.array(self.x), w=np.array(self.w), lam=self.lam,
            outputs={k: np.array(v) for k, v in self.outputs.items()}, counters=integ.counters, dt=integ.dt,
            rho_inf=integ.rho_inf, success=success, message=message,
            energy={k: np.array(v) for k, v in self.energy.items()}, max_constraint=self.max_g,
            max_velocity_constraint=self.max_gw, newton_constraint=integ.newton_constraint,
            initial_gap=integ.initial_gap, events=list(integ.events),
            warnings=list(mon.findings) if mon is not None else [],
            monitor_maxima=dict(mon.maxima) if mon is not None else {}, layout=layout, phases=list(integ.phases),
            local_error_tol=None if integ.control is None else integ.control.tol)
