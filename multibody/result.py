"""The result of a run: histories at the output steps, counters, constraint drift, events, warnings."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Counters:
    """What the integrator did (like solve_ivp's nfev, njev, nlu)."""

    steps: int = 0                    # accepted steps (event sub-steps included)
    newton_iterations: int = 0        # linear solves with the iteration matrix
    rejected_steps: int = 0           # steps whose Newton iteration failed with a fresh matrix (halved)
    error_rejections: int = 0         # error control: steps rejected for a local error above the tolerance
    floor_steps: int = 0              # error control: steps taken at dt_min with the error above the tolerance
    residual_evaluations: int = 0     # nfev
    jacobian_evaluations: int = 0     # njev: iteration matrices assembled
    factorizations: int = 0           # nlu
    event_trials: int = 0             # re-taken steps while locating events

    min_step: float = math.inf        # smallest and largest accepted step (s; event sub-steps included)
    max_step: float = 0.0

    def as_dict(self) -> dict:
        """The counters as {name: value} (min_step None before any step)."""
        d = dict(self.__dict__)
        if not math.isfinite(d["min_step"]):
            d["min_step"] = None
        return d

    def snapshot(self) -> dict:
        """The integer counters now (to difference over a phase)."""
        return {k: v for k, v in self.__dict__.items() if isinstance(v, int)}


@dataclass
class SimulationResult:
    """Histories at the output times and what the run cost.

    t (n,), x (n, n_x), w (n, n_w): states at the output steps (layout: system.body_slices);
    lam: list of λ arrays (their length changes when events switch joints);
    outputs: {name: array (n, ...)} of the requested output functions; energy: {kind: (n,)} if recorded;
    max_constraint: max |g| at the output states (m, or 1 for direction rows); max_velocity_constraint:
    max |G w + ∂g/∂t| there (m/s); newton_constraint: max |g| at the last Newton iterate of any step;
    initial_gap: max |g| of the given initial configuration before projection.
    """

    t: np.ndarray
    x: np.ndarray
    w: np.ndarray
    lam: list
    outputs: dict
    counters: Counters
    dt: float
    rho_inf: float
    success: bool = True
    message: str = ""
    energy: dict = field(default_factory=dict)
    max_constraint: float = 0.0
    max_velocity_constraint: float = 0.0
    newton_constraint: float = 0.0
    initial_gap: float = 0.0
    events: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    monitor_maxima: dict = field(default_factory=dict)
    wall_time: float = 0.0
    layout: dict = field(default_factory=dict, repr=False)
    # the runs between events: [{"start": s, "end": s, "ended_by": event name or None, "steps": ...,
    # "error_rejections": ..., "rejected_steps": ..., "newton_iterations": ..., "min_step": s, "max_step": s}]
    phases: list = field(default_factory=list)
    local_error_tol: float | None = None

    @property
    def ms_per_step(self) -> float:
        """Wall time per accepted step (ms)."""
        return 1e3 * self.wall_time / max(self.counters.steps, 1)

    def body(self, name: str) -> dict:
        """{r (n, 3), p (n, 4), q (n, m), v (n, 3), omega (n, 3) body frame, qd (n, m)} of one body."""
        xs, ws = self.layout[name]
        X, W = self.x[:, xs], self.w[:, ws]
        return {"r": X[:, 0:3], "p": X[:, 3:7], "q": X[:, 7:], "v": W[:, 0:3], "omega": W[:, 3:6], "qd": W[:, 6:]}

    def summary(self) -> str:
        """One line: steps, Newton iterations, evaluations, factorizations, rejections, constraint drift, ms/step."""
        c = self.counters
        steps = (f"{c.steps} steps of {self.dt:g} s" if self.local_error_tol is None else
                 f"{c.steps} steps of {c.min_step:.3g}..{c.max_step:.3g} s (local error tol "
                 f"{self.local_error_tol:g}, {c.error_rejections} rejected for the error)")
        return (f"{steps} (rho_inf {self.rho_inf:g}), {c.newton_iterations} Newton "
                f"iterations, {c.residual_evaluations} residuals, {c.jacobian_evaluations} iteration matrices, "
                f"{c.factorizations} factorizations, {c.rejected_steps} rejected; max |g| {self.max_constraint:.3g}, "
                f"max |Gw| {self.max_velocity_constraint:.3g}; {self.ms_per_step:.3f} ms/step")
