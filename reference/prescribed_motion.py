"""Prescribed rigid motion of an interface patch: time-dependent Dirichlet values.

A ``[[prescribed]]`` table of a case (reference/case.py, PrescribedSpec)
drives every node X of an interface patch along the rigid motion

    x(X, t) = R(t) (X − p) + p + d(t),   g(X, t) = x − X   (displacement, m)

R(t) = exp(θ(t) [n]×) turns by the angle θ(t) (rad, a time function) about
the unit axis n through the point p (the interface's reference point unless
``center`` is given); d(t) is a translation (m), one time function per
component. Velocity and acceleration follow by the chain rule,

    ġ = θ̇ [n]× R (X − p) + ḋ,   g̈ = (θ̈ [n]× + θ̇² [n]×²) R (X − p) + d̈,

with θ̇, θ̈, ḋ, d̈ from one-sided finite differences of the time functions
(only the initial state needs them: the integrator derives v and a of the
driven DOFs from their displacement history by the Newmark relations).

A linear analysis uses the linearised motion g = θ n × (X − p) + d (a
rigid motion of linear elasticity, strain-free); it is meaningless for a
large angle, so :func:`check_linear` rejects |θ| > ``LINEAR_ANGLE_LIMIT``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import InputError
from reference.components import skew

LINEAR_ANGLE_LIMIT = 0.1  # rad: θ²/2 = 0.5 % of the rotation itself is the neglected second-order motion


def rotation(axis, angle: float) -> np.ndarray:
    """exp(angle [n]×) for a unit axis n (Rodrigues), 3×3."""
    K = skew(np.asarray(axis, dtype=float))
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def forward_derivatives(f, t: float, h: float) -> tuple[float, float, float]:
    """(f, f', f'') at t from f(t), f(t+h), f(t+2h), f(t+3h): one-sided, second order.

    One-sided because the motion starts at t = 0 and a time function need not be
    defined (or meant) before it.
    """
    f0, f1, f2, f3 = (f(t + k * h) for k in range(4))
    d1 = (-3.0 * f0 + 4.0 * f1 - f2) / (2.0 * h)
    d2 = (2.0 * f0 - 5.0 * f1 + 4.0 * f2 - f3) / (h * h)
    return f0, d1, d2


@dataclass(frozen=True)
class RigidMotion:
    """The rigid motion of one prescribed patch (pure numpy).

    axis:   (3,) unit rotation axis n
    center: (3,) point p on the axis, m
    angle:  callable t -> θ (rad)
    translation: 3 callables t -> d_i (m)
    linear: use the linearised motion (linear analyses)
    """

    axis: np.ndarray
    center: np.ndarray
    angle: object
    translation: tuple
    linear: bool = False

    def displacement(self, X: np.ndarray, t: float) -> np.ndarray:
        """g(X, t) for node coordinates X (n, 3), m; returns (n, 3)."""
        r = X - self.center
        d = np.array([c(t) for c in self.translation])
        th = self.angle(t)
        if self.linear:
            return th * np.cross(self.axis, r) + d
        return r @ (rotation(self.axis, th) - np.eye(3)).T + d

    def rates(self, X: np.ndarray, t: float, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(ġ, g̈) at t for node coordinates X (n, 3): m/s and m/s², each (n, 3); ``h`` the difference step, s."""
        r = X - self.center
        th, dth, ddth = forward_derivatives(self.angle, t, h)
        dd = np.array([forward_derivatives(c, t, h) for c in self.translation])   # (3, 3): f, f', f''
        K = skew(self.axis)
        if self.linear:
            nr = np.cross(self.axis, r)
            return dth * nr + dd[:, 1], ddth * nr + dd[:, 2]
        Rr = r @ rotation(self.axis, th).T                    # R (X − p), row per node
        vel = dth * (Rr @ K.T) + dd[:, 1]
        acc = Rr @ (ddth * K + dth * dth * (K @ K)).T + dd[:, 2]
        return vel, acc


def motion_of(spec, point, linear: bool) -> RigidMotion:
    """The RigidMotion of a PrescribedSpec; ``point``: the interface's reference point (m)."""
    center = np.asarray(spec.center if spec.center is not None else point, dtype=float)
    return RigidMotion(np.asarray(spec.axis, dtype=float), center, spec.angle, tuple(spec.translation), linear)


def check_linear(specs, times, source: str = "case") -> None:
    """Raise InputError if a prescribed angle exceeds LINEAR_ANGLE_LIMIT at one of ``times`` (s)."""
    for i, spec in enumerate(specs):
        values = np.array([spec.angle(t) for t in times])
        k = int(np.argmax(np.abs(values)))
        if abs(values[k]) > LINEAR_ANGLE_LIMIT:
            raise InputError(
                f"{source}: prescribed[{i}] (interface '{spec.interface}') angle = '{spec.angle.text}' reaches "
                f"{values[k]:.4g} rad at t = {times[k]:.6g} s: a linear transient allows only small rotations "
                f"(|angle| <= {LINEAR_ANGLE_LIMIT} rad); set nonlinear = true in [analysis] for a large rotation")


# ---------------------------------------------------------------- on the mesh (DOLFINx)
class PrescribedPatch:
    """The driven DOFs of one interface patch and their values as PETSc Vecs.

    bcs:   homogeneous Dirichlet conditions on the patch (they mark the DOFs;
           the values come from :meth:`displacement`, :meth:`rates`)
    mask:  (n_owned_dofs,) bool, True on the patch's owned DOFs
    """

    def __init__(self, eb, iface, spec, linear: bool):
        from reference import dolfinx_compat as dfx
        from reference.supports import clamp_patches

        self.interface = iface.name
        self.spec = spec
        self.motion = motion_of(spec, iface.point, linear)
        self.bcs = clamp_patches(eb.V, eb.body, [iface.surface])
        marker = dfx.new_petsc_vec(eb.V)
        marker.set(1.0)
        dfx.set_bc(marker, self.bcs)
        self.mask = marker.getArray(readonly=True) == 0.0
        marker.destroy()
        X = eb.owned_node_coordinates()
        self._X = X[self.mask.reshape(-1, 3).any(axis=1)]
        self._rows = self.mask.reshape(-1, 3).any(axis=1)

    def _write(self, values: np.ndarray, out) -> None:
        arr = out.getArray()
        arr.reshape(-1, 3)[self._rows] = values
        out.setArray(arr)

    def displacement(self, t: float, out) -> None:
        """Write g(t) into the patch entries of ``out`` (a Vec of V's layout; other entries untouched)."""
        if self._X.size:
            self._write(self.motion.displacement(self._X, t), out)

    def rates(self, t: float, h: float, vel, acc) -> None:
        """Write ġ(t), g̈(t) into the patch entries of ``vel`` and ``acc``."""
        if self._X.size:
            v, a = self.motion.rates(self._X, t, h)
            self._write(v, vel)
            self._write(a, acc)
