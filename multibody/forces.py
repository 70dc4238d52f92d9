"""Force elements: the hook for applied forces (springs, dampers, motors' torques, cables, contact, ...).

A force element is any object with

    name: str
    markers: tuple[Marker, ...]                  the markers it reads (registered for fast kinematics)
    evaluate(t, state) -> ndarray (n_w,)         generalized force on the system's velocities w

and optionally

    jacobian(t, state) -> (K, C) | None          K = −∂f/∂x, C = −∂f/∂w, (n_w, n_w) dense, for the
                                                 Newton iteration matrix (omit for soft elements)
    marker_loads(t, state) -> [(marker, F, M)]   inertial force (N) and moment (N·m) it applies at each
                                                 marker (read by geometric stiffening and outputs)
    potential_energy(t, state) -> float          J, for energy balances

``state`` is a multibody.state.State: ``state.marker(mk)`` gives position,
orientation, velocities and the Jacobians Jp, Jr (3 × n_b) of a marker,
``state.generalized_force(mk, F, M)`` maps a force and torque at a marker to
w, ``state.joint_angle(j)`` the unwrapped angle of a revolute joint.
Time-dependent loads are functions of t (s). The elements below are the
examples for the pattern.
"""
from __future__ import annotations

from typing import Callable, Protocol, runtime_checkable

import numpy as np

from core.errors import InputError


@runtime_checkable
class ForceElement(Protocol):
    """The protocol of a force element: ``name``, ``markers`` and ``evaluate`` (see the module docstring)."""

    name: str
    markers: tuple

    def evaluate(self, t: float, state) -> np.ndarray:
        """The generalized force (n_w,) on the system's velocities w at time t (s)."""
        ...


def _as_function(value, name: str, what: str) -> Callable[[float], np.ndarray] | None:
    """A function of t from a constant 3-vector or a callable (None stays None)."""
    if value is None:
        return None
    if callable(value):
        return value
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"force element '{name}': {what} = {value!r}: give three finite components or a "
                         "function of t returning them")
    return lambda t: arr


class MarkerLoad:
    """Force (N) and torque (N·m) at a marker, inertial components, constant or functions of t.

    ``follower=True``: the given components are in the marker's frame (they turn with it).
    """

    def __init__(self, name: str, marker, force=None, torque=None, follower: bool = False):
        if force is None and torque is None:
            raise InputError(f"force element '{name}': give force = (Fx, Fy, Fz) and/or torque, constants or "
                             "functions of t")
        self.name = name
        self.marker = marker
        self.markers = (marker,)
        self.force = _as_function(force, name, "force")
        self.torque = _as_function(torque, name, "torque")
        self.follower = bool(follower)

    def _loads(self, t, state):
        F = None if self.force is None else np.asarray(self.force(t), dtype=float)
        M = None if self.torque is None else np.asarray(self.torque(t), dtype=float)
        if self.follower:
            Q = state.marker(self.marker).orientation
            F = None if F is None else Q @ F
            M = None if M is None else Q @ M
        return F, M

    def evaluate(self, t, state):
        """The generalized force (n_w,) of the force and torque at the marker at time t (s)."""
        F, M = self._loads(t, state)
        return state.generalized_force(self.marker, F, M)

    def marker_loads(self, t, state):
        """[(marker, F, M)]: the inertial force (N) and torque (N·m) at time t (zeros for the one not given)."""
        F, M = self._loads(t, state)
        return [(self.marker, np.zeros(3) if F is None else F, np.zeros(3) if M is None else M)]


class SpringDamper:
    """Point-to-point spring-damper between two markers: tension T = k (ℓ − ℓ₀) + c ℓ̇ (N), along the line.

    stiffness k (N/m), damping c (N·s/m), free length ℓ₀ (m; default: the initial distance, set when the
    system is assembled), preload T₀ (N) added to T.
    """

    def __init__(self, name: str, marker1, marker2, stiffness: float = 0.0, damping: float = 0.0,
                 free_length: float | None = None, preload: float = 0.0):
        self.name = name
        self.marker1, self.marker2 = marker1, marker2
        self.markers = (marker1, marker2)
        self.k, self.c, self.T0 = float(stiffness), float(damping), float(preload)
        if self.k < 0 or self.c < 0:
            raise InputError(f"spring-damper '{name}': stiffness {stiffness} and damping {damping} must be >= 0")
        self.free_length = None if free_length is None else float(free_length)

    def initialise(self, state) -> None:
        """Set the free length ℓ₀ to the current marker distance (m) if it was not given."""
        if self.free_length is None:
            d = state.marker(self.marker2).position - state.marker(self.marker1).position
            self.free_length = float(np.linalg.norm(d))

    def _geometry(self, state):
        m1, m2 = state.marker(self.marker1), state.marker(self.marker2)
        d = m2.position - m1.position
        ell = float(np.linalg.norm(d))
        if not ell > 0:
            raise InputError(f"spring-damper '{self.name}': the markers coincide (length 0): the line of action "
                             "is undefined")
        n = d / ell
        return m1, m2, n, ell, float(n @ (m2.velocity - m1.velocity))

    def tension(self, t, state) -> float:
        """T = k (ℓ − ℓ₀) + c ℓ̇ + T₀ (N); positive pulls the markers together."""
        _, _, _, ell, rate = self._geometry(state)
        return self.k * (ell - self.free_length) + self.c * rate + self.T0

    def evaluate(self, t, state):
        """The generalized force (n_w,): T n at marker 1 and −T n at marker 2, n the unit vector from 1 to 2."""
        m1, m2, n, ell, rate = self._geometry(state)
        T = self.k * (ell - self.free_length) + self.c * rate + self.T0
        f = state.generalized_force(self.marker1, T * n)
        return state.generalized_force(self.marker2, -T * n, out=f)

    def marker_loads(self, t, state):
        """[(marker, F, M)]: T n (N) at marker 1, −T n at marker 2, zero moments."""
        _, _, n, ell, rate = self._geometry(state)
        T = self.k * (ell - self.free_length) + self.c * rate + self.T0
        return [(self.marker1, T * n, np.zeros(3)), (self.marker2, -T * n, np.zeros(3))]

    def jacobian(self, t, state):
        """(K, C), dense (n_w, n_w): K = Jᵀ (k n nᵀ + (T/ℓ)(I − n nᵀ)) J, C = c Jᵀ n nᵀ J.

        J (3, n_w) maps δw to δ(p₂ − p₁); the derivatives of the marker Jacobians are left out.
        """
        m1, m2, n, ell, rate = self._geometry(state)
        T = self.k * (ell - self.free_length) + self.c * rate + self.T0
        nw = state.n_w
        J = np.zeros((3, nw))               # δd = J δw
        if m2.Jp is not None:
            J[:, m2.columns] += m2.Jp
        if m1.Jp is not None:
            J[:, m1.columns] -= m1.Jp
        Kl = self.k * np.outer(n, n) + (T / ell) * (np.eye(3) - np.outer(n, n))
        return J.T @ Kl @ J, self.c * (J.T @ np.outer(n, n) @ J)

    def potential_energy(self, t, state) -> float:
        """½ k (ℓ − ℓ₀)² + T₀ ℓ (J)."""
        _, _, _, ell, _ = self._geometry(state)
        return 0.5 * self.k * (ell - self.free_length) ** 2 + self.T0 * ell


class RotationalSpringDamper:
    """Torsion spring-damper at a revolute joint: torque τ = −k (φ − φ₀) − c φ̇ + τ₀ on side 2 about the axis
    (and −τ on side 1); φ = state.joint_angle(joint) (rad, continuous), k (N·m/rad), c (N·m·s/rad),
    τ₀ (N·m): a constant torque, e.g. a deployment spring's. φ₀ default: the initial angle.
    """

    def __init__(self, name: str, joint, stiffness: float = 0.0, damping: float = 0.0,
                 rest_angle: float | None = None, torque: float = 0.0):
        from multibody.joints import RevoluteJoint

        if not isinstance(joint, RevoluteJoint):
            raise InputError(f"rotational spring '{name}': joint '{getattr(joint, 'name', joint)}' is a "
                             f"{getattr(joint, 'kind', type(joint).__name__)} joint; it needs a revolute joint")
        self.name, self.joint = name, joint
        self.markers = joint.markers
        self.k, self.c, self.tau0 = float(stiffness), float(damping), float(torque)
        self.rest_angle = None if rest_angle is None else float(rest_angle)

    def initialise(self, state) -> None:
        """Set the rest angle φ₀ to the joint's current angle (rad) if it was not given."""
        if self.rest_angle is None:
            self.rest_angle = state.joint_angle(self.joint)

    def torque(self, t, state) -> float:
        """τ = −k (φ − φ₀) − c φ̇ + τ₀ (N·m) on side 2 about the joint axis (once per state: evaluate and
        marker_loads read it)."""
        memo = state.memo
        tau = memo.get(id(self))
        if tau is None:
            tau = -self.k * (state.joint_angle(self.joint) - self.rest_angle) + self.tau0
            if self.c:
                tau -= self.c * state.joint_angle_rate(self.joint)
            memo[id(self)] = tau
        return tau

    def evaluate(self, t, state):
        """The generalized force (n_w,) of τ about the joint axis on side 2 and −τ on side 1."""
        tau = self.torque(t, state)
        f = np.zeros(state.n_w)
        for cols, row in state.joint_axis_jacobian(self.joint):
            f[cols] += tau * row
        return f

    def jacobian(self, t, state):
        """(K, C) = (k a aᵀ, c a aᵀ), dense (n_w, n_w), with a = ∂φ/∂w the joint axis row."""
        nw = state.n_w
        a = np.zeros(nw)
        for cols, row in state.joint_axis_jacobian(self.joint):
            a[cols] += row
        aa = np.outer(a, a)
        return self.k * aa, self.c * aa

    def marker_loads(self, t, state):
        """[(marker, F, M)]: moments −τ z₁ on marker 1 and τ z₁ on marker 2 (N·m), zero forces."""
        tau = self.torque(t, state)
        _, F1, _, _ = state.joint_frames(self.joint)
        z = F1[:, 2]
        return [(self.joint.marker1, np.zeros(3), -tau * z), (self.joint.marker2, np.zeros(3), tau * z)]

    def potential_energy(self, t, state) -> float:
        """½ k (φ − φ₀)² − τ₀ (φ − φ₀) (J)."""
        dphi = state.joint_angle(self.joint) - self.rest_angle
        return 0.5 * self.k * dphi ** 2 - self.tau0 * dphi


class ConstantTorque(RotationalSpringDamper):
    """A constant torque τ₀ (N·m) at a revolute joint: on side 2 about the axis, −τ₀ on side 1 — the
    RotationalSpringDamper with k = c = 0 (no Jacobian; potential energy −τ₀ (φ − φ_initial))."""

    def __init__(self, name: str, joint, torque: float):
        super().__init__(name, joint, 0.0, 0.0, torque=torque)

    def jacobian(self, t, state):
        """None: a constant torque adds nothing to the iteration matrix."""
        return None
