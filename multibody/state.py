"""The state of a system at one time, as force elements, events and outputs see it.

A :class:`State` wraps the global arrays x (configuration: per body r, p, q),
w (velocities: per body v inertial, ω body frame, q̇), ẇ and λ with the
kinematics the system computed for them. Arrays it hands out are views that
stay valid while the state is current (a force element must not keep them);
:meth:`State.copy` gives an independent one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class BodyState:
    """One body: r (3,) m, p (4,) quaternion, A (3, 3), q (m,), v (3,) m/s inertial, omega (3,) rad/s body frame,
    qd (m,), w_columns (slice into w)."""

    r: np.ndarray
    p: np.ndarray
    A: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    qd: np.ndarray
    w_columns: slice

    @property
    def omega_inertial(self) -> np.ndarray:
        """Angular velocity A ω in the inertial frame (rad/s), shape (3,)."""
        return self.A @ self.omega


@dataclass(frozen=True)
class MarkerState:
    """One marker: position (3,) m, orientation Q (3, 3) (marker axes -> inertial), velocity (3,) m/s,
    angular_velocity (3,) rad/s (inertial), Jp, Jr (3, n_b) and columns (n_b,) of w (None on the ground)."""

    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    Jp: np.ndarray | None
    Jr: np.ndarray | None
    columns: np.ndarray | None


class State:
    """x, w, ẇ, λ at time t with cached kinematics (system.State(t, x, w) makes one)."""

    def __init__(self, system, t: float, x: np.ndarray, w: np.ndarray, wd: np.ndarray | None = None,
                 lam: np.ndarray | None = None):
        self.system = system
        self.t = float(t)
        self.x, self.w = x, w
        self.wd = np.zeros_like(w) if wd is None else wd
        self.lam = np.zeros(system.n_c) if lam is None else lam
        self._A: list | None = None
        self._A_flat = None
        self._mk: list | None = None
        self._joint_cache: dict = {}
        self._marker_cache: dict = {}
        # scratch for force elements: values computed once per state (cleared with the kinematics)
        self.memo: dict = {}

    @property
    def n_w(self) -> int:
        """Number of velocity coordinates (length of w)."""
        return self.w.shape[0]

    def copy(self) -> "State":
        """An independent State: copies of x, w, ẇ and λ (kinematics recomputed on demand)."""
        return State(self.system, self.t, self.x.copy(), self.w.copy(), self.wd.copy(), self.lam.copy())

    # -------------------------------------------------------------- caches
    def _set_kinematics(self, A_list, mk_list) -> None:
        self._A, self._mk = A_list, mk_list
        self._A_flat = None
        self._joint_cache = {}
        self._marker_cache = {}
        self.memo = {}

    def _ensure(self) -> None:
        if self._A is None:
            A_list, mk_list = self.system.kinematics(self.x, copy=True)
            self._A, self._mk = A_list, mk_list

    def kinematics(self):
        """(A per group, marker kinematics per group) of this state (System.kinematics), computed once."""
        self._ensure()
        return self._A, self._mk

    def rotations_flat(self) -> np.ndarray:
        """A (n_bodies, 3, 3) of all bodies, in group order (the system's flat body index)."""
        if self._A_flat is None:
            self._ensure()
            self._A_flat = self._A[0] if len(self._A) == 1 else np.concatenate(self._A)
        return self._A_flat

    # -------------------------------------------------------------- bodies
    def body(self, body) -> BodyState:
        """The state of ``body`` (a Body or its name)."""
        self._ensure()
        sys = self.system
        b = sys.body(body)
        gi, i = sys.body_location[id(b)]
        grp = sys.groups[gi]
        xb = grp.x_blocks(self.x)[i]
        wb = grp.w_blocks(self.w)[i]
        w0 = grp.w_slice.start + i * grp.n
        return BodyState(xb[0:3], xb[3:7], self._A[gi][i], xb[7:], wb[0:3], wb[3:6], wb[6:], slice(w0, w0 + grp.n))

    # -------------------------------------------------------------- markers
    def marker(self, marker) -> MarkerState:
        """Position, orientation, velocities and Jacobians of a marker (registered with the system or not)."""
        # keyed by (body, name): Marker objects are light handles made anew by body.marker(name)
        key = (id(marker.body), marker.name)
        hit = self._marker_cache.get(key)
        if hit is not None:
            return hit
        ms = self._marker_state(marker)
        self._marker_cache[key] = ms
        return ms

    def _marker_state(self, marker) -> MarkerState:
        if marker.body is None:
            z = np.zeros(3)
            return MarkerState(marker.point, marker.orientation, z, z, None, None, None)
        self._ensure()
        sys = self.system
        gi, k = sys.marker_location(marker)
        if k is None:
            p, Q, J = sys.single_marker(marker, self.x, self._A[gi])
            p, Q, J = p[0], Q[0], J[0]
            cols = sys.marker_columns(marker)
        else:
            p, Q, J = (a[k] for a in self._mk[gi])
            cols = sys.groups[gi].markers.columns[k]
        Jp, Jr = J[0:3], J[3:6]
        wb = self.w[cols]
        return MarkerState(p, Q, Jp @ wb, Jr @ wb, Jp, Jr, cols)

    def generalized_force(self, marker, force=None, torque=None, out: np.ndarray | None = None) -> np.ndarray:
        """The generalized force (n_w,) of a force (N) and torque (N·m), inertial, applied at ``marker``."""
        out = np.zeros(self.n_w) if out is None else out
        if marker.body is None:
            return out
        ms = self.marker(marker)
        if force is not None:
            out[ms.columns] += np.asarray(force) @ ms.Jp
        if torque is not None:
            out[ms.columns] += np.asarray(torque) @ ms.Jr
        return out

    # -------------------------------------------------------------- joints
    def joint_frames(self, joint):
        """(p1, F1, p2, F2): marker positions and joint frames (inertial) of both sides."""
        key = id(joint)
        hit = self._joint_cache.get(key)
        if hit is None:
            m1, m2 = self.marker(joint.marker1), self.marker(joint.marker2)
            hit = self._joint_cache[key] = (m1.position, m1.orientation @ joint.frame1, m2.position,
                                            m2.orientation @ joint.frame2)
        return hit

    # angle, rate and axis Jacobian of a joint are read by several force elements and events per evaluation
    # (a hinge's spring, friction, latch and two cable loops): each is computed once per state (the cache is
    # cleared with the kinematics)
    def _set_revolute_batch(self, joints, P1, F1, J1, cols1, P2, F2, J2, cols2) -> None:
        """Frames, angles, rates and axis rows of a batch of revolute joints at once, from the kinematics the
        system's evaluation computed for its joint batch (P (k, 3), F (k, 3, 3), J (k, 6, n) or None on the
        ground, cols (k, n)); the same values joint_frames, joint_angle, joint_angle_rate and
        joint_axis_jacobian compute one joint at a time."""
        cache = self._joint_cache
        phi = np.arctan2(np.einsum("ki,ki->k", F1[:, :, 1], F2[:, :, 0]), np.einsum("ki,ki->k", F1[:, :, 0], F2[:, :, 0]))
        z = F1[:, :, 2]
        w = self.w
        om = np.zeros_like(z)
        rows1 = rows2 = None
        if J1 is not None:
            Jr1 = J1[:, 3:6]
            om -= np.einsum("kin,kn->ki", Jr1, w[cols1])
            rows1 = -np.einsum("ki,kin->kn", z, Jr1)
        if J2 is not None:
            Jr2 = J2[:, 3:6]
            om += np.einsum("kin,kn->ki", Jr2, w[cols2])
            rows2 = np.einsum("ki,kin->kn", z, Jr2)
        rate = np.einsum("ki,ki->k", z, om)
        memory = self.system.angle_memory
        for i, j in enumerate(joints):
            key = id(j)
            cache[key] = (P1[i], F1[i], P2[i], F2[i])
            a = float(phi[i])
            ref = memory.get(key)
            if ref is None:
                self.system.track_angle(j, a)
            else:
                a = float(a + _TWO_PI * round((ref - a) / _TWO_PI))
            cache[("angle", key)] = a
            cache[("rate", key)] = float(rate[i])
            axis = []
            if rows1 is not None:
                axis.append((cols1[i], rows1[i]))
            if rows2 is not None:
                axis.append((cols2[i], rows2[i]))
            cache[("axis", key)] = axis

    def joint_angle(self, joint) -> float:
        """Rotation (rad) of a revolute joint's side 2 about its axis, continuous over the run (not wrapped)."""
        key = ("angle", id(joint))
        hit = self._joint_cache.get(key)
        if hit is not None:
            return hit
        _, F1, _, F2 = self.joint_frames(joint)
        phi = math.atan2(F1[:, 1] @ F2[:, 0], F1[:, 0] @ F2[:, 0])
        ref = self.system.angle_memory.get(id(joint))
        if ref is None:
            self.system.track_angle(joint, phi)
        else:
            phi += _TWO_PI * round((ref - phi) / _TWO_PI)
        phi = float(phi)
        self._joint_cache[key] = phi
        return phi

    def joint_angle_rate(self, joint) -> float:
        """d/dt of joint_angle (rad/s): z₁·(ω₂ − ω₁), inertial angular velocities of the markers."""
        key = ("rate", id(joint))
        hit = self._joint_cache.get(key)
        if hit is not None:
            return hit
        m1, m2 = self.marker(joint.marker1), self.marker(joint.marker2)
        _, F1, _, _ = self.joint_frames(joint)
        rate = float(F1[:, 2] @ (m2.angular_velocity - m1.angular_velocity))
        self._joint_cache[key] = rate
        return rate

    def joint_axis_jacobian(self, joint):
        """[(columns, row)] for side 1 and 2 with d(angle) = Σ row·δw[columns] (z₁ᵀ(Jr₂ δw₂ − Jr₁ δw₁)).

        The arrays are shared by the callers of this state: read them, do not modify them."""
        key = ("axis", id(joint))
        hit = self._joint_cache.get(key)
        if hit is not None:
            return hit
        m1, m2 = self.marker(joint.marker1), self.marker(joint.marker2)
        _, F1, _, _ = self.joint_frames(joint)
        z = F1[:, 2]
        out = []
        if m1.Jr is not None:
            out.append((m1.columns, -(z @ m1.Jr)))
        if m2.Jr is not None:
            out.append((m2.columns, z @ m2.Jr))
        self._joint_cache[key] = out
        return out
