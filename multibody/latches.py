"""Latches: a revolute joint that locks with a stiff torsion spring when it reaches an angle.

    latch = Latch(name, joint, angle, stiffness, damping=0.0, capture=0.0)
    latch.attach(system)          # = system.add_force(latch); system.add_event(latch.event)

The latch owns an :class:`~multibody.events.Event` on the joint angle φ
(state.joint_angle, continuous): with s = sign(angle − φ_initial) (the
direction of travel from the joint's initial angle), the event function is
φ − (angle − s·capture) with direction s, so it fires when the hinge comes
within ``capture`` (rad) of the latch angle. On the event the latch engages
and records ``latch.time`` (s; None before); from then on it is a torsion
spring at the joint,

    τ = −k (φ − angle) − c φ̇          (on side 2 about the axis; −τ on side 1)

k = ``stiffness`` (N·m/rad), c = ``damping`` (N·m·s/rad). Until it engages
it is a force element that costs nothing: evaluate returns a shared zero
vector, jacobian None, no marker loads, no energy. Once engaged the event
function is constant (the latch does not fire again). ``initialise``
(called when a run starts) releases it, so a system can be run again.
"""
from __future__ import annotations

import math

import numpy as np

from core.errors import InputError
from multibody.events import Event
from multibody.forces import RotationalSpringDamper
from multibody.joints import RevoluteJoint


class Latch:
    """Locking torsion spring that engages at ``angle`` (see the module docstring)."""

    def __init__(self, name: str, joint, angle: float, stiffness: float, damping: float = 0.0,
                 capture: float = 0.0):
        if not isinstance(joint, RevoluteJoint):
            raise InputError(f"latch '{name}': joint '{getattr(joint, 'name', joint)}' is a "
                             f"{getattr(joint, 'kind', type(joint).__name__)} joint; a latch needs a revolute joint")
        vals = {}
        for what, value, ok, fix in (("angle", angle, lambda v: True, "the latch angle (rad)"),
                                     ("stiffness", stiffness, lambda v: v > 0, "the locking stiffness (N·m/rad, > 0)"),
                                     ("damping", damping, lambda v: v >= 0, "the locking damping (N·m·s/rad, >= 0)"),
                                     ("capture", capture, lambda v: v >= 0,
                                      "the capture range before the latch angle (rad, >= 0)")):
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise InputError(f"latch '{name}': {what} = {value!r} is not a number; give {fix}") from None
            if not (math.isfinite(v) and ok(v)):
                raise InputError(f"latch '{name}': {what} = {value!r}; give {fix}")
            vals[what] = v
        travel = vals["angle"] - joint.initial_angle
        if travel == 0.0:
            raise InputError(f"latch '{name}': angle = {angle!r} rad is the joint '{joint.name}''s initial angle: "
                             "the latch angle must lie in the direction of travel from it")
        if vals["capture"] >= abs(travel):
            raise InputError(f"latch '{name}': capture = {capture!r} rad reaches back past the initial angle "
                             f"({joint.initial_angle:g} rad; travel {abs(travel):g} rad): give a smaller capture")
        self.name, self.joint = name, joint
        self.markers = joint.markers
        self.angle, self.stiffness, self.damping, self.capture = (vals["angle"], vals["stiffness"], vals["damping"],
                                                                  vals["capture"])
        self.direction = 1 if travel > 0 else -1
        self.trigger_angle = self.angle - self.direction * self.capture
        self.spring = RotationalSpringDamper(name, joint, self.stiffness, self.damping, rest_angle=self.angle)
        self.engaged = False
        self.time: float | None = None
        self._zeros = np.zeros(0)
        self.event = Event(f"latch {name}", self._function, action=self._engage, direction=self.direction)

    def __repr__(self) -> str:
        state = f"engaged at t = {self.time:.6g} s" if self.engaged else "open"
        return f"Latch({self.name!r}, {self.joint.name!r}, angle={self.angle:g}, {state})"

    def attach(self, system) -> "Latch":
        """Add the latch to ``system`` as a force element and its event."""
        system.add_force(self)
        system.add_event(self.event)
        return self

    # ---------------------------------------------------------------- the event
    def _function(self, t, state) -> float:
        if self.engaged:
            return float(self.direction)            # stays on the far side: never fires again
        return state.joint_angle(self.joint) - self.trigger_angle

    def _engage(self, t, state, system):
        self.engaged = True
        self.time = float(t)

    def initialise(self, state) -> None:
        """Release (a run starts open)."""
        self.engaged = False
        self.time = None

    # ---------------------------------------------------------------- force element
    def torque(self, t, state) -> float:
        """τ (N·m) on side 2 about the axis: 0 until engaged."""
        return self.spring.torque(t, state) if self.engaged else 0.0

    def evaluate(self, t, state):
        """The generalized force (n_w,) of the locking spring once engaged; before, a shared zero vector."""
        if self.engaged:
            return self.spring.evaluate(t, state)
        if self._zeros.shape[0] != state.n_w:
            self._zeros = np.zeros(state.n_w)
        return self._zeros

    def jacobian(self, t, state):
        """The locking spring's (K, C) once engaged; None before."""
        return self.spring.jacobian(t, state) if self.engaged else None

    def marker_loads(self, t, state):
        """The locking spring's [(marker, F, M)] once engaged; [] before."""
        return self.spring.marker_loads(t, state) if self.engaged else []

    def potential_energy(self, t, state) -> float:
        """½ k (φ − angle)² (J) once engaged; 0 before."""
        return self.spring.potential_energy(t, state) if self.engaged else 0.0
