"""Marker kinematics, batched over the markers of one body group.

For a marker on body b with reference point x_P and modal motion (U; Θ)
(6 × m), at configuration (r, A, q):

    s   = x_P + U q                          body-frame position
    p   = r + A s                            inertial position
    Q   = A R(Θ q)                           orientation (marker axes -> inertial)
    ṗ   = Jp w_b,  Jp = [ I,  −A s̃,  A U ]          (3 × (6 + m))
    ω_P = Jr w_b,  Jr = [ 0,   A,    A T(Θq) Θ ]    (inertial angular velocity)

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
        self.Jp = np.zeros((k, 3, n))
        self.Jr = np.zeros((k, 3, n))
        for i in range(3):
            self.Jp[:, i, i] = 1.0
        # global w columns of each marker's body
        w0 = group.w_slice.start
        self.columns = w0 + self.body[:, None] * n + np.arange(n)[None, :]

    def __len__(self) -> int:
        return len(self.markers)

    def evaluate(self, x: np.ndarray, A: np.ndarray):
        """(p (k, 3), Q (k, 3, 3), Jp (k, 3, n), Jr (k, 3, n)) at configuration x with the group's A (nb, 3, 3).

        Jp and Jr are this set's own arrays, overwritten by the next call.
        """
        xb = self.group.x_blocks(x)
        Ak = A[self.body]
        r = xb[self.body, 0:3]
        if self.deforming:
            q = xb[self.body, 7:]
            s = self.xP + (self.U @ q[:, :, None])[:, :, 0]
        else:
            s = self.xP
        p = r + (Ak @ s[:, :, None])[:, :, 0]
        self.Jp[:, :, 3:6] = -(Ak @ skew(s))
        self.Jr[:, :, 3:6] = Ak
        if self.group.m:
            self.Jp[:, :, 6:] = Ak @ self.U
            if self.rotating:
                R, T = rotation_and_tangent((self.Th @ q[:, :, None])[:, :, 0])
                Q = Ak @ R
                self.Jr[:, :, 6:] = Ak @ (T @ self.Th)
            else:
                Q = Ak
        else:
            Q = Ak
        return p, Q, self.Jp, self.Jr
