"""The result of a run: histories at the output steps, counters, constraint drift, events, warnings."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Counters:
    """What the integrator did (like solve_ivp's nfev, njev, nlu)."""

    steps: int = 0                    # accepted steps (event sub-steps included)
    newton_iterations: int = 0        # linear solves with the iteration matrix
    rejected_steps: int = 0           # steps whose Newton iteration failed with a fresh matrix (halved)
    residual_evaluations: int = 0     # nfev
    jacobian_evaluations: int = 0     # njev: iteration matrices assembled
    factorizations: int = 0           # nlu
    event_trials: int = 0             # re-taken steps while locating events

    def as_dict(self) -> dict:
        """The counters as {name: int}."""
        return dict(self.__dict__)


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
        return (f"{c.steps} steps of {self.dt:g} s (rho_inf {self.rho_inf:g}), {c.newton_iterations} Newton "
                f"iterations, {c.residual_evaluations} residuals, {c.jacobian_evaluations} iteration matrices, "
                f"{c.factorizations} factorizations, {c.rejected_steps} rejected; max |g| {self.max_constraint:.3g}, "
                f"max |Gw| {self.max_velocity_constraint:.3g}; {self.ms_per_step:.3f} ms/step")
