"""Joint motors: prescribed motion of a revolute joint as a rheonomic constraint.

    JointMotor(name, joint, start, profile, duration, angle)

One extra equation on the revolute joint's two markers and joint frames
(the motor reads the frames of the joint it drives, so there is one hinge,
not two):

    g = φ − φ_p(t) = 0,    φ = atan2(y₁·x₂, x₁·x₂) unwrapped,
    φ_p(t) = φ_i                                  t < start (holding)
           = φ_i + angle · s((t − start)/duration)   during the move
           = φ_i + angle                            after start + duration

with φ_i the joint's initial angle (RevoluteJoint.initial_angle: the angle
of the assembled configuration) and s(u) = 10u³ − 15u⁴ + 6u⁵ ("smooth_step":
zero velocity and acceleration at both ends) or s(u) = u ("ramp"). The
measured angle is unwrapped onto the branch nearest φ_p(t), so it is
continuous past ±π for any motion the constraint follows. With
δφ = z₁·(δπ₂ − δπ₁) the coefficient rows are a₁ = a₂ = 0, b₁ = −z₁,
b₂ = +z₁; ∂g/∂t = −φ̇_p (System._constraint_rate: central differences of g).

The multiplier λ is the motor torque: the reaction moment on side 2 is
−b₂ λ = −λ z₁, so the torque the motor applies to side 2 about z₁ (positive
in the sense of a growing joint angle) is τ = −λ (:meth:`JointMotor.torque`).
Add the motor with ``system.add_joint(motor)`` next to the revolute joint.
"""
from __future__ import annotations

import math

import numpy as np

from core.errors import InputError
from multibody.joints import Joint, RevoluteJoint

PROFILES = ("smooth_step", "ramp")


def profile_shape(profile: str, u: float) -> tuple[float, float, float]:
    """s(u), s'(u), s''(u) on [0, 1] of a profile: "ramp" s = u, "smooth_step" s = 10u³ − 15u⁴ + 6u⁵.

    Shared by the joint motors and the scenes' load ramps (a point force's ``time = {type =
    "smooth_step", duration}``).
    """
    if profile == "ramp":
        return u, 1.0, 0.0
    return (u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


class JointMotor(Joint):
    """Prescribed angle of a revolute joint (one rheonomic equation; see the module docstring)."""

    n_equations = 1
    kind = "motor"
    rheonomic = True

    def __init__(self, name: str, joint, start: float, profile: str, duration: float, angle: float):
        if not isinstance(joint, RevoluteJoint):
            raise InputError(f"joint motor '{name}': joint '{getattr(joint, 'name', joint)}' is a "
                             f"{getattr(joint, 'kind', type(joint).__name__)} joint; a motor drives a revolute joint")
        if profile not in PROFILES:
            raise InputError(f"joint motor '{name}': profile = {profile!r}: give one of {', '.join(PROFILES)}")
        vals = {}
        for what, value, ok, fix in (("start", start, lambda v: v >= 0, "the time (s, >= 0) the move begins"),
                                     ("duration", duration, lambda v: v > 0, "the length of the move (s, > 0)"),
                                     ("angle", angle, lambda v: True, "the rotation of the move (rad)")):
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise InputError(f"joint motor '{name}': {what} = {value!r} is not a number; give {fix}") from None
            if not (math.isfinite(v) and ok(v)):
                raise InputError(f"joint motor '{name}': {what} = {value!r}; give {fix}")
            vals[what] = v
        self.joint = joint
        super().__init__(name, joint.marker1, joint.marker2, joint.axis)
        self.start, self.duration, self.angle = vals["start"], vals["duration"], vals["angle"]
        self.profile = profile

    # the joint frames are the driven joint's (one hinge): read through, never stored
    @property
    def frame1(self):
        """Joint frame of side 1 in its marker's axes (3, 3): the driven joint's."""
        return self.joint.frame1

    @frame1.setter
    def frame1(self, value):
        """Ignored: the frames are the driven joint's."""
        pass

    @property
    def frame2(self):
        """Joint frame of side 2 in its marker's axes (3, 3): the driven joint's."""
        return self.joint.frame2

    @frame2.setter
    def frame2(self, value):
        """Ignored: the frames are the driven joint's."""
        pass

    @property
    def frames_defined(self):
        """Whether the driven joint's frames are defined."""
        return self.joint.frames_defined

    @frames_defined.setter
    def frames_defined(self, value):
        """Ignored: the frames are the driven joint's."""
        pass

    def define_frames(self, Q1, Q2) -> None:
        """Define the driven joint's frames from Q1, Q2 unless they are defined already."""
        if not self.joint.frames_defined:
            self.joint.define_frames(Q1, Q2)

    @property
    def initial_angle(self) -> float:
        """φ_i (rad): the driven joint's angle at the assembled configuration."""
        return self.joint.initial_angle

    # ---------------------------------------------------------------- the profile
    def _s(self, u: float) -> tuple[float, float, float]:
        """s(u), s'(u), s''(u) of the profile on [0, 1]."""
        return profile_shape(self.profile, u)

    def _phase(self, t: float) -> float | None:
        u = (t - self.start) / self.duration
        return None if u <= 0.0 or u >= 1.0 else u

    def profile_angle(self, t: float) -> float:
        """φ_p(t) − φ_i (rad): 0 before start, ``angle`` after start + duration."""
        u = self._phase(t)
        if u is None:
            return 0.0 if t <= self.start else self.angle
        return self.angle * self._s(u)[0]

    def profile_rate(self, t: float) -> float:
        """dφ_p/dt (rad/s)."""
        u = self._phase(t)
        return 0.0 if u is None else self.angle * self._s(u)[1] / self.duration

    def profile_acceleration(self, t: float) -> float:
        """d²φ_p/dt² (rad/s²) (the ramp's is zero inside and infinite at its ends)."""
        u = self._phase(t)
        return 0.0 if u is None else self.angle * self._s(u)[2] / self.duration ** 2

    # ---------------------------------------------------------------- equations
    def equations(self, t, p1, F1, p2, F2):
        """g = φ − φ_p(t) (1,) with φ unwrapped onto the branch nearest φ_p, c1 = [0, −z₁], c2 = [0, z₁] (1, 6)."""
        target = self.initial_angle + self.profile_angle(t)
        phi = math.atan2(F1[:, 1] @ F2[:, 0], F1[:, 0] @ F2[:, 0])
        phi += 2.0 * math.pi * round((target - phi) / (2.0 * math.pi))
        z = F1[:, 2]
        c1 = np.zeros((1, 6))
        c2 = np.zeros((1, 6))
        c1[0, 3:6] = -z
        c2[0, 3:6] = z
        return np.array([phi - target]), c1, c2

    # ---------------------------------------------------------------- the torque
    def torque(self, state) -> float:
        """τ (N·m): the torque the motor applies to the joint's side 2 about z₁ (−λ; −τ on side 1)."""
        rows = state.system.joint_rows.get(id(self))
        if rows is None:
            raise InputError(f"joint motor '{self.name}' is not an active joint of this system: add it with "
                             "system.add_joint(motor)")
        return -float(state.lam[rows[0]])
