"""Events: a function of the state whose sign change is located in time, then an action.

    Event(name, function, action=None, direction=0, terminal=False, impact=False)

* ``function(t, state) -> float``: evaluated after every accepted step;
* a sign change between two steps (``direction`` +1: rising only, −1:
  falling only, 0: both) is located by re-taking the step from its start
  with a shorter step τ (Illinois regula falsi on τ, bisection fallback)
  until τ is known within ``time_tolerance`` (s); the integrator then
  accepts the step to t_n + τ (just past the crossing) and calls
* ``action(t, state, system)``: may switch joints (``joint.active``),
  change parameters of force elements, redefine joint frames
  (``joint.define_frames``); return "stop" to end the run (as ``terminal``).
  After it the integrator rebuilds the constraints if the active set
  changed, projects the velocities onto the constraints when ``impact`` is
  true or the set changed (a perfectly plastic impact: the mass-weighted
  projection, which conserves momentum in the constrained directions), and
  restarts from consistent accelerations;
* the run continues on the original step grid.

Latches (a revolute joint that locks at an angle), motor switch-on times
and cable slack are events of this kind.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass
class Event:
    """A watched function of (t, state), its action and how its sign changes are located (see the module docstring)."""

    name: str
    function: Callable
    action: Callable | None = None
    direction: int = 0
    terminal: bool = False
    impact: bool = False
    time_tolerance: float = 1e-9

    def crossed(self, before: float, after: float) -> bool:
        """Whether before -> after is a sign change this event watches (zero counts as reached)."""
        if self.direction >= 0 and before < 0.0 <= after:
            return True
        if self.direction <= 0 and before > 0.0 >= after:
            return True
        return False


def locate(f: Callable[[float], float], f0: float, f1: float, h: float, tol: float, max_iterations: int = 60):
    """τ in (0, h] with f changing sign between 0 and τ, |τ − τ*| <= tol (Illinois), and the number of trials.

    f(τ) re-takes the step with length τ; f0 = f(0), f1 = f(h) have different signs (or f1 = 0).
    """
    lo, hi, flo, fhi = 0.0, h, f0, f1
    side = 0
    n = 0
    while hi - lo > tol and n < max_iterations:
        if fhi == 0.0:
            break
        tau = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
        if not (lo < tau < hi) or n % 4 == 3:      # keep the bracket shrinking
            tau = 0.5 * (lo + hi)
        ft = f(tau)
        n += 1
        if (ft > 0) == (fhi > 0) and ft != 0.0:
            hi, fhi = tau, ft
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo = tau, ft
            if side == 1:
                fhi *= 0.5
            side = 1
            if ft == 0.0:
                hi, fhi = tau, ft
                break
    return hi, n
