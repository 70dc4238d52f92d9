"""Joints: holonomic constraints g(x, t) = 0 between two markers (a body and a body, or a body and the ground).

Each side k = 1, 2 of a joint has a marker (position p_k, orientation Q_k,
multibody.markers) and a constant joint frame R₀,k, so the joint frame is
F_k = Q_k R₀,k with axes (x_k, y_k, z_k). Because the marker follows the
interface's condensed motion, the joint frame moves with the local
deformation. The frames are defined when the system is assembled (or when
:meth:`Joint.define_frames` is called, e.g. by an event): both coincide with
one inertial frame whose z axis is the joint ``axis``.

==========  ====  ==========================================================
joint       eqs   g
==========  ====  ==========================================================
spherical   3     p₂ − p₁
point       1–2   e_c·(p₂ − p₁), c in components (SphericalJoint(..., components=("x", "z")))
revolute    5     p₂ − p₁;  z₁·x₂, z₁·y₂                (rotation about z)
fixed       6     p₂ − p₁;  x₁·y₂, y₁·z₂, z₁·x₂
prismatic   5     x₁·y₂, y₁·z₂, z₁·x₂;  d·x₁, d·y₁, d = p₂ − p₁  (sliding along z)
==========  ====  ==========================================================

Every equation is written as δg = a₁·δp₁ + b₁·δπ₁ + a₂·δp₂ + b₂·δπ₂ with δπ
the inertial virtual rotation of a marker (δ(e·f) = (e × f)·(δπ_e − δπ_f));
a joint returns the coefficients c_k = [a_k, b_k] (ne × 6) of each side, so
the constraint Jacobian of side k is c_k [Jp_k; Jr_k] and the reaction on
side k at its marker is force −a_kᵀλ, moment −b_kᵀλ.

A new joint type subclasses :class:`Joint`, sets ``n_equations`` and
implements :meth:`Joint.equations` for one joint (or the vectorised
:meth:`Joint.batch_equations` for speed); ``t`` lets it be rheonomic
(prescribed motion; set ``rheonomic = True``).
"""
from __future__ import annotations

import numpy as np

from core.errors import InputError
from multibody.bodies import Marker
from multibody.rotations import cross, frame_with_axis


class Joint:
    """Base class: two markers, a joint frame on each side, ``active`` (switchable by events)."""

    n_equations = 0
    kind = "joint"
    needs_axis = False
    rheonomic = False

    def __init__(self, name: str, marker1: Marker, marker2: Marker, axis=None):
        if not isinstance(marker1, Marker) or not isinstance(marker2, Marker):
            raise InputError(f"joint '{name}': give two markers (body.marker(NAME) or ground.marker(NAME, point))")
        if marker1.body is None and marker2.body is None:
            raise InputError(f"joint '{name}': both markers are on the ground ({marker1.label}, {marker2.label})")
        if marker1.body is not None and marker1.body is marker2.body:
            raise InputError(f"joint '{name}': both markers are on body '{marker1.body.name}'; a joint connects "
                             "two bodies or a body and the ground")
        if self.needs_axis:
            if axis is None:
                raise InputError(f"joint '{name}' ({self.kind}): give axis = (x, y, z), the joint axis in the "
                                 "inertial frame at the initial configuration")
            axis = np.asarray(axis, dtype=float).reshape(3)
            if not np.linalg.norm(axis) > 0:
                raise InputError(f"joint '{name}': axis {axis.tolist()} has zero length")
        self.name = name
        self.marker1, self.marker2 = marker1, marker2
        self.axis = None if axis is None else np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        self.active = True
        self.frame1 = np.eye(3)
        self.frame2 = np.eye(3)
        self.frames_defined = False

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {self.marker1.label}, {self.marker2.label})"

    @property
    def markers(self):
        """(marker1, marker2)."""
        return (self.marker1, self.marker2)

    def define_frames(self, Q1: np.ndarray, Q2: np.ndarray) -> None:
        """Joint frames from the markers' current orientations: both equal F (z = axis; F = Q₁ without axis)."""
        F = frame_with_axis(self.axis) if self.axis is not None else np.asarray(Q1, dtype=float)
        self.frame1 = np.asarray(Q1).T @ F
        self.frame2 = np.asarray(Q2).T @ F
        self.frames_defined = True

    # ---------------------------------------------------------------- equations
    def equations(self, t: float, p1, F1, p2, F2):
        """One joint: g (ne,), c1, c2 (ne, 6) from positions p (3,) and joint frames F (3, 3) of both sides."""
        raise NotImplementedError(f"{type(self).__name__}.equations")

    @classmethod
    def batch_equations(cls, joints, t: float, p1, F1, p2, F2):
        """k joints of this class: g (k, ne), c1, c2 (k, ne, 6); p (k, 3), F (k, 3, 3)."""
        k = len(joints)
        ne = cls.n_equations
        g = np.empty((k, ne))
        c1, c2 = np.empty((k, ne, 6)), np.empty((k, ne, 6))
        for i, j in enumerate(joints):
            g[i], c1[i], c2[i] = j.equations(t, p1[i], F1[i], p2[i], F2[i])
        return g, c1, c2

    @staticmethod
    def reaction(lam: np.ndarray, c1, c2):
        """(F1, M1, F2, M2): force (N) and moment (N·m), inertial, on each side at its marker from λ (ne,)."""
        r1, r2 = -(c1.T @ lam), -(c2.T @ lam)
        return r1[0:3], r1[3:6], r2[0:3], r2[3:6]


_ROWS: dict = {}


def _rows(k: int, ne: int, n_position: int):
    """Fresh coefficient arrays c1, c2 (k, ne, 6) with the position rows −I / +I in the first n_position rows."""
    key = (k, ne, n_position)
    if key not in _ROWS:
        c1 = np.zeros((k, ne, 6))
        c2 = np.zeros((k, ne, 6))
        for i in range(n_position):
            c1[:, i, i] = -1.0
            c2[:, i, i] = 1.0
        _ROWS[key] = (c1, c2)
    c1, c2 = _ROWS[key]
    return c1.copy(), c2.copy()


def _dot_rows(F1, F2, pairs, g, c1, c2, row0: int) -> None:
    """Rows e·f = 0 for (axis of F1, axis of F2) pairs: g = e·f, b1 = e × f, b2 = −b1."""
    for r, (i, j) in enumerate(pairs):
        e, f = F1[:, :, i], F2[:, :, j]
        g[:, row0 + r] = np.einsum("ki,ki->k", e, f)
        c = cross(e, f)
        c1[:, row0 + r, 3:6] = c
        c2[:, row0 + r, 3:6] = -c


_LOCK3 = ((0, 1), (1, 2), (2, 0))


def _line_rows(F1, d, g, c1, c2, row0: int) -> None:
    """Rows d·x₁ = d·y₁ = 0 (marker 2 on the line along z₁ through marker 1), d = p₂ − p₁:
    a₁ = −e, a₂ = e, b₁ = e × d (δe = δπ₁ × e)."""
    for r in (0, 1):
        e = F1[:, :, r]
        g[:, row0 + r] = np.einsum("ki,ki->k", d, e)
        c1[:, row0 + r, 0:3] = -e
        c2[:, row0 + r, 0:3] = e
        c1[:, row0 + r, 3:6] = cross(e, d)


_AXES = ("x", "y", "z")


def _components(name, components) -> tuple:
    """The inertial components of a point constraint: a non-empty sequence of distinct "x", "y", "z"."""
    try:
        comps = tuple(str(c).lower() for c in components)
    except TypeError:
        comps = ()
    if not comps or any(c not in _AXES for c in comps) or len(set(comps)) != len(comps):
        raise InputError(f"joint '{name}': components = {components!r}: give distinct inertial axes from "
                         "\"x\", \"y\", \"z\" (e.g. (\"x\", \"z\"): the point may slide along y)")
    return comps


class SphericalJoint(Joint):
    """Ball joint: the markers coincide (3 equations).

    ``components`` (default ("x", "y", "z")): the inertial translation components held, g_c = e_c·(p₂ − p₁)
    with e_c the fixed inertial unit axes; a subset (e.g. ("x", "z"): the point slides freely along y) makes
    the joint a :class:`PointJoint` of len(components) equations (one subclass per combination, so that the
    system batches joints of equal shape together).
    """

    n_equations = 3
    kind = "spherical"
    components = _AXES

    def __new__(cls, name=None, marker1=None, marker2=None, components=_AXES, axis=None):
        """A SphericalJoint for all three axes, else the PointJoint class that holds only ``components``."""
        if cls is SphericalJoint or cls is PointJoint:
            comps = _components(name, components)
            cls = SphericalJoint if (comps == _AXES and cls is SphericalJoint) else PointJoint.for_components(comps)
        return object.__new__(cls)

    def __init__(self, name: str, marker1: Marker, marker2: Marker, components=_AXES, axis=None):
        comps = _components(name, components)
        if comps != type(self).components:
            raise InputError(f"joint '{name}': components = {components!r}, but {type(self).__name__} holds "
                             f"{type(self).components}: create it as SphericalJoint(name, m1, m2, components)")
        super().__init__(name, marker1, marker2, axis)          # an axis only orients the (unused) joint frames

    @classmethod
    def batch_equations(cls, joints, t, p1, F1, p2, F2):
        """k joints: g = p₂ − p₁ (k, 3), c1 = [−I, 0], c2 = [I, 0] (k, 3, 6)."""
        c1, c2 = _rows(len(joints), 3, 3)
        return p2 - p1, c1, c2


class PointJoint(SphericalJoint):
    """Point constraint on selected inertial translation components: g_c = e_c·(p₂ − p₁), c in components.

    Made by ``SphericalJoint(name, m1, m2, components=(...))`` (or ``PointJoint(...)``) with a subset of
    ("x", "y", "z"); each combination is its own subclass (fixed ``n_equations`` per class for the batches).
    """

    kind = "point"
    components: tuple = ()
    _index = np.zeros(0, dtype=int)
    _classes: dict = {}

    @classmethod
    def for_components(cls, comps: tuple) -> type:
        """The PointJoint subclass that holds ``comps`` (a tuple of "x", "y", "z"), made once and cached."""
        if comps not in PointJoint._classes:
            idx = np.array([_AXES.index(c) for c in comps], dtype=int)
            PointJoint._classes[comps] = type(f"PointJoint_{''.join(comps)}", (PointJoint,),
                                              {"n_equations": len(comps), "components": comps, "_index": idx,
                                               "__module__": __name__})
        return PointJoint._classes[comps]

    @classmethod
    def batch_equations(cls, joints, t, p1, F1, p2, F2):
        """k joints: g = (p₂ − p₁) in the held components (k, ne), c1, c2 (k, ne, 6) with −1 / +1 there."""
        k, idx = len(joints), cls._index
        ne = len(idx)
        c1, c2 = np.zeros((k, ne, 6)), np.zeros((k, ne, 6))
        rows = np.arange(ne)
        c1[:, rows, idx] = -1.0
        c2[:, rows, idx] = 1.0
        return (p2 - p1)[:, idx], c1, c2


class RevoluteJoint(Joint):
    """Hinge about ``axis`` (inertial at the initial configuration): 5 equations, rotation about z of the joint frame.

    ``initial_angle`` (rad): the joint angle of the initial configuration (default 0: angles are measured from
    it), e.g. the fold angle of a stowed panel; state.joint_angle(joint) starts there.
    """

    n_equations = 5
    kind = "revolute"
    needs_axis = True

    def __init__(self, name: str, marker1: Marker, marker2: Marker, axis=None, initial_angle: float = 0.0):
        super().__init__(name, marker1, marker2, axis)
        self.initial_angle = float(initial_angle)

    def define_frames(self, Q1: np.ndarray, Q2: np.ndarray) -> None:
        """Both joint frames on the axis, side 2's turned by initial_angle about it (joint angle = initial_angle)."""
        super().define_frames(Q1, Q2)
        c, s = np.cos(self.initial_angle), np.sin(self.initial_angle)
        self.frame2 = self.frame2 @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @classmethod
    def batch_equations(cls, joints, t, p1, F1, p2, F2):
        """k joints: g (k, 5) = (p₂ − p₁; z₁·x₂, z₁·y₂), c1, c2 (k, 5, 6)."""
        k = len(joints)
        g = np.empty((k, 5))
        g[:, 0:3] = p2 - p1
        c1, c2 = _rows(k, 5, 3)
        _dot_rows(F1, F2, ((2, 0), (2, 1)), g, c1, c2, 3)
        return g, c1, c2

    @staticmethod
    def angle(F1: np.ndarray, F2: np.ndarray) -> float:
        """Rotation of frame 2 about z₁ (rad, in (−π, π]): atan2(y₁·x₂, x₁·x₂)."""
        return float(np.arctan2(F1[:, 1] @ F2[:, 0], F1[:, 0] @ F2[:, 0]))


class PinnedRevoluteJoint(RevoluteJoint):
    """The point seat of a two-seat hinge: a revolute joint (its frames, angle and axis for springs, motors and
    latches) whose axis direction is held by an :class:`InlineJoint` at the second seat, so it holds only the
    point (3 equations). Together: 3 + 2 = 5 equations, statically determinate (the axial force at this seat,
    the radial forces shared by both), where a revolute joint plus a spherical joint at the second seat would
    be over-constrained by 3.
    """

    n_equations = 3
    kind = "revolute"

    @classmethod
    def batch_equations(cls, joints, t, p1, F1, p2, F2):
        """k joints: g = p₂ − p₁ (k, 3), c1 = [−I, 0], c2 = [I, 0] (k, 3, 6); the axis is held elsewhere."""
        c1, c2 = _rows(len(joints), 3, 3)
        return p2 - p1, c1, c2


class InlineJoint(Joint):
    """Point on a line: marker 2 stays on the line through marker 1 along the joint axis z₁ (2 equations,
    d·x₁ = d·y₁ = 0 with d = p₂ − p₁); free to slide along it and to turn. The second seat of a two-seat hinge."""

    n_equations = 2
    kind = "inline"
    needs_axis = True

    @classmethod
    def batch_equations(cls, joints, t, p1, F1, p2, F2):
        """k joints: g (k, 2) = (d·x₁, d·y₁) with d = p₂ − p₁, c1, c2 (k, 2, 6)."""
        k = len(joints)
        g = np.empty((k, 2))
        c1, c2 = _rows(k, 2, 0)
        _line_rows(F1, p2 - p1, g, c1, c2, 0)
        return g, c1, c2


class FixedJoint(Joint):
    """Rigid connection: position and orientation locked (6 equations)."""

    n_equations = 6
    kind = "fixed"

    @classmethod
    def batch_equations(cls, joints, t, p1, F1, p2, F2):
        """k joints: g (k, 6) = (p₂ − p₁; x₁·y₂, y₁·z₂, z₁·x₂), c1, c2 (k, 6, 6)."""
        k = len(joints)
        g = np.empty((k, 6))
        g[:, 0:3] = p2 - p1
        c1, c2 = _rows(k, 6, 3)
        _dot_rows(F1, F2, _LOCK3, g, c1, c2, 3)
        return g, c1, c2


class PrismaticJoint(Joint):
    """Slider along ``axis`` (inertial at the initial configuration): orientation locked, d ⟂ x₁, y₁ (5 equations)."""

    n_equations = 5
    kind = "prismatic"
    needs_axis = True

    @classmethod
    def batch_equations(cls, joints, t, p1, F1, p2, F2):
        """k joints: g (k, 5) = (x₁·y₂, y₁·z₂, z₁·x₂; d·x₁, d·y₁) with d = p₂ − p₁, c1, c2 (k, 5, 6)."""
        k = len(joints)
        g = np.empty((k, 5))
        c1, c2 = _rows(k, 5, 0)
        _dot_rows(F1, F2, _LOCK3, g, c1, c2, 0)
        _line_rows(F1, p2 - p1, g, c1, c2, 3)
        return g, c1, c2

    @staticmethod
    def displacement(p1, F1, p2) -> float:
        """Slide (m) of marker 2 along z₁ from marker 1."""
        return float((np.asarray(p2) - np.asarray(p1)) @ F1[:, 2])


JOINT_TYPES = {"spherical": SphericalJoint, "revolute": RevoluteJoint, "fixed": FixedJoint,
               "prismatic": PrismaticJoint, "inline": InlineJoint}
