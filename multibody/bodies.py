"""Bodies and markers: rigid bodies, floating-frame flexible bodies, the ground.

A :class:`Body` is its inertia (multibody.inertia.BodyInertia; m = 0 for a
rigid body), its markers and the effects switched on for it. A marker is a
point of the body where joints and force elements attach:

* an interface marker (flexible body from a modal data file) moves with the
  interface's condensed motion: in the body frame its position is
  x_ref + U q and its orientation R(Θ q), where the 6 × m rows
  (U; Θ) = /interfaces/<name>/motion are Bᵀφ of every mode (translation and
  rotation of the interface's reference point, the patch's rigid fit);
* a point marker is fixed in the body frame (U = Θ = 0).

Only these 6 × m numbers per marker enter the equations, never the nodes of
the patch.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.errors import InputError
from multibody.geometric_stiffness import GeometricStiffening
from multibody.inertia import BodyInertia, select_modes


@dataclass(frozen=True)
class MarkerDef:
    """A marker of a body: reference point (m, body frame) and motion per mode (6, m): rows ux uy uz rx ry rz."""

    point: np.ndarray
    motion: np.ndarray
    interface: str | None = None


@dataclass(frozen=True, eq=False)
class Marker:
    """A handle on a body's marker (``body`` is None on the ground, whose markers have a fixed ``orientation``)."""

    body: "Body | None"
    name: str
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.eye(3))

    @property
    def label(self) -> str:
        """"<body>.<marker>" ("ground.<marker>" on the ground), for messages."""
        return f"{self.body.name if self.body is not None else 'ground'}.{self.name}"

    @property
    def definition(self) -> MarkerDef:
        """The marker's MarkerDef: the body's entry, or on the ground the fixed point with no modes (6, 0)."""
        if self.body is None:
            return MarkerDef(np.asarray(self.point, dtype=float), np.zeros((6, 0)))
        return self.body.markers[self.name]


class Body:
    """One body of a multibody system.

    inertia:   BodyInertia (m = inertia.n_modes modal coordinates; 0 = rigid)
    markers:   {name: MarkerDef}
    damping:   structural damping D q̇ on (the inertia's modal damping) — an effect
    geometric_stiffening: GeometricStiffening or None — an effect
    geometric_stiffness_data: the file's unit K_geo matrices even when the effect is off (validity monitor)
    size:      a length (m) of the body: the scale of its Newton tolerance and of the validity monitor
    """

    def __init__(self, name: str, inertia: BodyInertia, markers: dict | None = None, *, damping: bool = False,
                 geometric_stiffening: GeometricStiffening | None = None, size: float | None = None,
                 source: str = "", frequencies_hz=None, geometric_stiffness_data: GeometricStiffening | None = None,
                 second_order: tuple | None = None):
        if not isinstance(name, str) or not name or name == "ground":
            raise InputError(f"body name {name!r}: give a non-empty name other than 'ground'")
        self.name = name
        self.inertia = inertia
        self.markers: dict[str, MarkerDef] = dict(markers or {})
        self.damping = bool(damping)
        self.geometric_stiffening = geometric_stiffening
        self.geometric_stiffness_data = geometric_stiffness_data or geometric_stiffening
        self.source = source or name
        self.frequencies_hz = None if frequencies_hz is None else np.asarray(frequencies_hz, dtype=float)
        self.size = float(size) if size is not None else _size_from(inertia, self.markers)
        m = inertia.n_modes
        for n, d in self.markers.items():
            if d.motion.shape != (6, m):
                raise InputError(f"body '{name}': marker '{n}' has motion of shape {d.motion.shape}, the body "
                                 f"{m} modes (needs (6, {m}))")
        if damping and m == 0:
            raise InputError(f"body '{name}': damping = true on a rigid body (no modes): switch it off")
        self.second_order = None
        if second_order is not None:
            k2, k3 = (np.asarray(a, dtype=float) for a in second_order)
            if m == 0 or k2.shape != (m, m, m) or k3.shape != (m, m, m, m):
                raise InputError(f"body '{name}': second-order tensors of shapes {k2.shape}, {k3.shape} do not fit "
                                 f"its {m} modes (need ({m}, {m}, {m}) and ({m}, {m}, {m}, {m}))")
            self.second_order = (k2, k3)
        if geometric_stiffening is not None and geometric_stiffening.n_modes != m:
            raise InputError(f"body '{name}': geometric stiffening has {geometric_stiffening.n_modes} modes, "
                             f"the body {m}")

    def __repr__(self) -> str:
        return f"Body({self.name!r}, modes={self.n_modes}, markers={list(self.markers)})"

    @property
    def n_modes(self) -> int:
        """Number m of modal coordinates (0: rigid)."""
        return self.inertia.n_modes

    @property
    def flexible(self) -> bool:
        """Whether the body has modal coordinates (m > 0)."""
        return self.n_modes > 0

    def marker(self, name: str, point=None) -> Marker:
        """The marker ``name``; with ``point`` (m, body frame), define a point marker of that name first."""
        if point is not None:
            p = np.asarray(point, dtype=float).reshape(3)
            old = self.markers.get(name)
            if old is not None and (old.interface is not None or not np.allclose(old.point, p)):
                raise InputError(f"body '{self.name}': marker '{name}' exists already (at {old.point.tolist()}); "
                                 "choose another name")
            self.markers[name] = MarkerDef(p, np.zeros((6, self.n_modes)))
        if name not in self.markers:
            raise InputError(f"body '{self.name}': no marker '{name}' (markers: {', '.join(self.markers) or 'none'}); "
                             "interfaces of the modal data file are markers, or give point=(x, y, z)")
        return Marker(self, name, self.markers[name].point)


class Ground:
    """The inertial frame. ``marker(name, point, orientation)`` gives a fixed marker."""

    name = "ground"

    def __init__(self):
        self.markers: dict[str, Marker] = {}

    def marker(self, name: str, point=(0.0, 0.0, 0.0), orientation=None) -> Marker:
        """A fixed ground marker ``name`` at ``point`` (m, inertial) with ``orientation`` (3, 3; default identity).

        The marker is stored in ``ground.markers`` under its name (a later call with the same name replaces it).
        """
        p = np.asarray(point, dtype=float).reshape(3)
        R = np.eye(3) if orientation is None else np.asarray(orientation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-10) or np.linalg.det(R) < 0:
            raise InputError(f"ground marker '{name}': orientation must be a rotation matrix (3 × 3, RᵀR = I, det 1)")
        mk = Marker(None, name, p, R)
        self.markers[name] = mk
        return mk


def rigid_body(name: str, mass: float, centre_of_mass=(0.0, 0.0, 0.0), inertia=None, markers: dict | None = None,
               size: float | None = None) -> Body:
    """A rigid body: mass (kg), centre of mass (m, body frame), inertia about the centre of mass (kg·m², body
    axes), point markers {name: (x, y, z)} (m, body frame)."""
    inv = BodyInertia.rigid(mass, centre_of_mass, inertia, source=f"rigid body '{name}'")
    mk = {n: MarkerDef(np.asarray(p, dtype=float).reshape(3), np.zeros((6, 0))) for n, p in (markers or {}).items()}
    return Body(name, inv, mk, size=size, source=f"rigid body '{name}'")


def flexible_body(data, name: str | None = None, *, modes=None, flexible: bool = True, damping: bool = False,
                  geometric_stiffening: bool = False, second_order: bool = False) -> Body:
    """A floating-frame body from a modal data file (path or ModalData).

    modes: None (all), n (the first n) or indices into the file's modes.
    flexible=False: the rigid body with the file's mass properties (no modal coordinates, no effects).
    damping: structural damping from /reduced/damping. geometric_stiffening: K_geo(t) from
    /geometric_stiffness/<case>. second_order: the reduced SVK terms K2(q, q) + K3(q, q, q) of model C from
    /second_order/k2, k3 (the elastic force of large deformation). Every interface of the file is a marker.
    """
    from reduction.modal_data import ModalData, read_modal_data

    if not isinstance(data, ModalData):
        data = read_modal_data(data)
    src = data.source or "modal data"
    name = name or str(data.attr("/", "title", "body"))
    sel = select_modes(data, modes) if flexible else np.zeros(0, dtype=int)
    inv = BodyInertia.from_modal_data(data, sel if flexible else None, flexible=flexible)
    markers = {}
    for iface in data.interfaces:
        attrs = data.attrs.get(f"/interfaces/{iface}", {})
        if "point" not in attrs:
            raise InputError(f"{src}: /interfaces/{iface} has no 'point' attribute (the reference point): "
                             "re-run `nomo reduce` with this nomo")
        motion = np.asarray(data[f"/interfaces/{iface}/motion"], dtype=float)[:, sel]
        markers[iface] = MarkerDef(np.asarray(attrs["point"], dtype=float).reshape(3), motion, iface)
    if flexible and damping and not np.any(inv.modal_damping):
        raise InputError(f"{src}: damping = true but /reduced/damping is zero (the body file has "
                         "options.damping type = \"none\"); give rayleigh or modal damping there, or switch it off")
    if geometric_stiffening and not flexible:
        raise InputError(f"{src}: geometric stiffening needs a flexible body (flexible = false given)")
    # the unit matrices are read whenever the file has them: the validity monitor's buckling check uses them
    # even when the effect is off
    kgeo_data = None
    if flexible and (geometric_stiffening or data.geometric_stiffness_cases):
        kgeo_data = GeometricStiffening.from_modal_data(data, sel)
    so = None
    if second_order:
        if not flexible:
            raise InputError(f"{src}: second-order terms need a flexible body (flexible = false given)")
        if "/second_order/k2" not in data or "/second_order/k3" not in data:
            raise InputError(f"{src}: second_order = true but the file has no /second_order/k2, k3: reduce the body "
                             "with options.second_order = true (the scene's second_order effect does)")
        ix = np.ix_
        k2 = np.asarray(data["/second_order/k2"], dtype=float)[ix(sel, sel, sel)]
        k3 = np.asarray(data["/second_order/k3"], dtype=float)[ix(sel, sel, sel, sel)]
        so = (k2, k3)
    size = None
    if "/mesh/node_coordinates" in data:
        X = np.asarray(data["/mesh/node_coordinates"], dtype=float)
        if X.size:
            size = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
    return Body(name, inv, markers, damping=bool(damping and flexible),
                geometric_stiffening=kgeo_data if geometric_stiffening else None, size=size, source=src,
                frequencies_hz=np.asarray(data.frequencies_hz)[sel], geometric_stiffness_data=kgeo_data,
                second_order=so)


def _size_from(inertia: BodyInertia, markers: dict) -> float:
    """A length of the body: the larger of twice the radius of gyration and the marker spread (1 m if neither)."""
    c = inertia.centre_of_mass
    Ic = inertia.inertia - inertia.mass * (c @ c * np.eye(3) - np.outer(c, c))
    r = 2.0 * np.sqrt(max(np.trace(Ic), 0.0) / (2.0 * inertia.mass))
    for d in markers.values():
        r = max(r, float(np.linalg.norm(d.point - c)))
    return r if r > 0 else 1.0
