"""Marker kinematics, batched over the markers of one body group.

For a marker on body b with reference point x_P and modal motion (U; Θ)
(6 × m), at configuration (r, A, q):

    s   = x_P + U q                          body-frame position
    p   = r + A s                            inertial position
    Q   = A R(Θ q)                           orientation (marker axes -> inertial)
    ṗ   = Jp w_b,  Jp = [ I,  −A s̃,  A U ]          (3 × (6 + m))
    ω_P = Jr w_b,  Jr = [ 0,   A,    A T(Θq) Θ ]    (inertial angular velocity)

stored together as J = [Jp; Jr] (6 × (6 + m)).

T is the spatial tangent of the rotation vector (rotations.rotation_and_tangent).
A joint frame is Q R₀ with a constant R₀ of the joint side.
"""
from __future__ import annotations

import numpy as np

from multibody.rotations import rotation_and_tangent, skew


class MarkerSet:
    """The markers of one BodyGroup (index ``k`` in registration order)."""

    def __init__(self, group, markers):
        self.group = group
        self.markers = list(markers)
        k = len(self.markers)
        m, n = group.m, group.n
        self.index = {id(mk): i for i, mk in enumerate(self.markers)}
        body_pos = {id(b): i for i, b in enumerate(group.bodies)}
        self.body = np.array([body_pos[id(mk.body)] for mk in self.markers], dtype=int)
        defs = [mk.definition for mk in self.markers]
        self.xP = np.array([d.point for d in defs], dtype=float).reshape(k, 3)
        mot = np.array([d.motion for d in defs], dtype=float).reshape(k, 6, m)
        self.U = np.ascontiguousarray(mot[:, 0:3, :])
        self.Th = np.ascontiguousarray(mot[:, 3:6, :])
        self.deforming = bool(m and np.any(mot))
        self.rotating = bool(m and np.any(self.Th))
        self.J = np.zeros((k, 6, n))
        self.Jp = self.J[:, 0:3]
        self.Jr = self.J[:, 3:6]
        for i in range(3):
            self.J[:, i, i] = 1.0
        # global w columns of each marker's body
        w0 = group.w_slice.start
        self.columns = w0 + self.body[:, None] * n + np.arange(n)[None, :]

    def __len__(self) -> int:
        return len(self.markers)

    def evaluate(self, x: np.ndarray, A: np.ndarray):
        """(p (k, 3), Q (k, 3, 3), J (k, 6, n)) at configuration x with the group's A (nb, 3, 3).

        J = [Jp; Jr] is this set's own array, overwritten by the next call.
        """
        xb = x[self.group.x_slice].reshape(self.group.nb, self.group.nx)[self.body]
        Ak = A[self.body]
        J = self.J
        if self.deforming:
            qc = xb[:, 7:, None]
            s = self.xP + (self.U @ qc)[:, :, 0]
        else:
            s = self.xP
        p = xb[:, 0:3] + (Ak @ s[:, :, None])[:, :, 0]
        J[:, 0:3, 3:6] = Ak @ skew(-s)
        J[:, 3:6, 3:6] = Ak
        Q = Ak
        if self.group.m:
            J[:, 0:3, 6:] = Ak @ self.U
            if self.rotating:
                R, T = rotation_and_tangent((self.Th @ qc)[:, :, 0])
                Q = Ak @ R
                J[:, 3:6, 6:] = Ak @ (T @ self.Th)
        return p, Q, J
