"""Yoke of the solar array: a planar A-frame of solid aluminium bars joining the
spacecraft hinge line (root) to the first panel's hinge line (tip).

Coordinates (m): the frame lies in the plane of x and y, symmetric about
x = 0, extruded through the bar height z in [0, bar_height]. The root hinge
line is y = 0, the tip hinge line y = length; both hinge axes run along x at
z = bar_height / 2.

* Seat blocks: four rectangular blocks (``seat_width`` along x,
  ``seat_depth`` along y) centred at x = -/+ root_x on the root line and
  x = -/+ tip_x on the tip line ('a' = lower x, 'b' = higher x). Their outer
  faces are the hinge seats ``root_a``, ``root_b`` (plane y = 0, outward
  normal -y) and ``tip_a``, ``tip_b`` (plane y = length, normal +y); the
  default tip spacing (+/- 0.7 m) is the panel's bracket spacing, so the
  panel's ``hinge_y0_a``/``hinge_y0_b`` seats meet ``tip_a``/``tip_b`` face to
  face when the panel (meshes/panel.py coordinates) is placed at
  (-panel length / 2, length + bracket_length, bar_height / 2 - thickness / 2).
* Legs: bars of width ``bar_width`` (perpendicular to their axis) whose axes
  run from the root seat centre (-/+root_x, 0) to the tip seat centre
  (-/+tip_x, length), cut by the seat blocks' inner faces y = seat_depth and
  y = length - seat_depth (parallelograms in the layout).
* Cross bar: a bar of width ``bar_width`` along y, centred at y = crossbar_y,
  between the legs' inner edges (a trapezoid in the layout).

The layout is a union of non-overlapping polygons (blocks split at the leg
edges, legs split at the cross bar), so its area is the sum of their areas
in closed form, and each piece is four-sided, which meshes it structured for
hexahedra (see :func:`meshes.gmsh_tools.transfinite_layout`).
Physical volume: ``aluminium``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

import gmsh

from core.errors import InputError, MeshError
from meshes.gmsh_tools import (
    Patch,
    add_physical,
    cell_type_counts,
    entities_in_box,
    extrude_layout,
    generate,
    set_size_field,
    transfinite_layout,
)
from meshes.options import MeshOptions

MATERIAL = "aluminium"
INTERFACES = ("root_a", "root_b", "tip_a", "tip_b")

# Characteristic element size in m when options.size is None (measured at
# order 2: tetrahedra 8.1k nodes, 24k vector DOFs; hexahedra in 2 layers
# 8.9k nodes, 27k DOFs).
DEFAULT_SIZE = 0.03

# Structured Q2 hexahedra, 2 layers through the bar height, as for the panels
# (performance.md measured hexahedra the better element per DOF on thin
# panels; for these stocky bars the structured mesh is the tidier one too).
DEFAULT_OPTIONS = MeshOptions(hex=True, order=2, layers=2)


@dataclass(frozen=True)
class YokeDims:
    """Dimensions of the yoke in m (see the module docstring for the coordinates)."""

    length: float = 1.0        # root hinge line (y = 0) to tip hinge line (y = length)
    root_x: float = 0.25       # root seats at x = -/+ root_x
    tip_x: float = 0.7         # tip seats at x = -/+ tip_x (the panel's bracket spacing)
    bar_width: float = 0.04    # in-plane bar width, perpendicular to the bar axis
    bar_height: float = 0.04   # along z
    seat_width: float = 0.1    # seat blocks along x
    seat_depth: float = 0.04   # seat blocks along y
    crossbar_y: float = 0.5    # cross bar centre line

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or value <= 0:
                raise InputError(f"yoke dimension `{f.name}` = {value!r}: must be a positive length in m (default {f.default})")
        sw, sd, w = self.seat_width, self.seat_depth, self.bar_width
        for name in ("root_x", "tip_x"):
            if getattr(self, name) <= sw / 2:
                raise InputError(
                    f"yoke: `{name}` = {getattr(self, name):g} m makes the two seat blocks (seat_width {sw:g} m) "
                    f"overlap; make it larger than {sw / 2:g} m"
                )
        if not (sd < self.crossbar_y - w / 2 and self.crossbar_y + w / 2 < self.length - sd):
            raise InputError(
                f"yoke: `crossbar_y` = {self.crossbar_y:g} m puts the cross bar (width {w:g} m) into a seat block; "
                f"keep it within ({sd + w / 2:g}, {self.length - sd - w / 2:g}) m"
            )
        offset = abs(self.tip_x - self.root_x) * sd / self.length + self.half_width
        if offset >= sw / 2:
            raise InputError(
                f"yoke: the legs (horizontal width {2 * self.half_width:g} m) leave the seat blocks' inner faces "
                f"{offset:g} m off the seat centre, beyond the block half-width {sw / 2:g} m; "
                "make `seat_width` larger or `bar_width` smaller"
            )
        # The legs cannot meet at the cross bar: their axes stay beyond
        # seat_width / 2 from x = 0 (checked above), which exceeds half_width.

    # -- geometry -----------------------------------------------------------
    @property
    def half_width(self) -> float:
        """Half the legs' width measured along x (bar_width / cos of the leg angle)."""
        return 0.5 * self.bar_width * math.hypot(self.length, self.tip_x - self.root_x) / self.length

    def axis_x(self, y: float) -> float:
        """x of the axis of leg 'b' (x > 0) at height y; leg 'a' is its mirror image."""
        return self.root_x + (self.tip_x - self.root_x) * y / self.length

    def inner_x(self, y: float) -> float:
        """x of the inner edge of leg 'b' at y."""
        return self.axis_x(y) - self.half_width

    def pieces(self) -> list[tuple[str, list[tuple[float, float]]]]:
        """The layout: (role, counter-clockwise quadrilateral [(x, y)] * 4) for every piece."""
        L, sd, sw, w, hw = self.length, self.seat_depth, self.seat_width, self.bar_width, self.half_width
        levels = [sd, self.crossbar_y - w / 2, self.crossbar_y + w / 2, L - sd]
        out = []
        for side, sign in (("a", -1.0), ("b", 1.0)):
            def x_at(y, dx):  # a point on leg `side`, dx = -1 / +1: its lower / higher x edge
                return sign * self.axis_x(y) + dx * hw

            for lo, hi in zip(levels[:-1], levels[1:]):
                out.append((f"leg_{side}", [(x_at(lo, -1), lo), (x_at(lo, 1), lo), (x_at(hi, 1), hi), (x_at(hi, -1), hi)]))
            for end, xc, y0, y1, y_leg in (
                ("root", sign * self.root_x, 0.0, sd, sd),
                ("tip", sign * self.tip_x, L - sd, L, L - sd),
            ):
                cuts = [xc - sw / 2, x_at(y_leg, -1), x_at(y_leg, 1), xc + sw / 2]
                for xa, xb in zip(cuts[:-1], cuts[1:]):
                    out.append((f"{end}_{side}", [(xa, y0), (xb, y0), (xb, y1), (xa, y1)]))
        yb, yc = levels[1], levels[2]
        xb, xc = self.inner_x(yb), self.inner_x(yc)
        out.append(("crossbar", [(-xb, yb), (xb, yb), (xc, yc), (-xc, yc)]))
        return out

    # -- closed forms -------------------------------------------------------
    def area(self) -> float:
        """Area of the layout in m^2: blocks + legs (parallelograms) + cross bar (trapezoid)."""
        blocks = 4 * self.seat_width * self.seat_depth
        legs = 2 * (2 * self.half_width) * (self.length - 2 * self.seat_depth)
        crossbar = self.bar_width * 2 * self.inner_x(self.crossbar_y)  # mean of the parallel sides x height
        return blocks + legs + crossbar

    def volumes(self) -> dict[str, float]:
        """Closed-form volume in m^3 of the physical volume: layout area × bar height."""
        return {MATERIAL: self.area() * self.bar_height}

    def patches(self) -> dict[str, Patch]:
        """Closed-form Patch (area, centroid, outward normal) of every hinge seat, by name."""
        seat = self.seat_width * self.bar_height
        zc = self.bar_height / 2
        return {
            "root_a": Patch(seat, (-self.root_x, 0.0, zc), (0.0, -1.0, 0.0)),
            "root_b": Patch(seat, (self.root_x, 0.0, zc), (0.0, -1.0, 0.0)),
            "tip_a": Patch(seat, (-self.tip_x, self.length, zc), (0.0, 1.0, 0.0)),
            "tip_b": Patch(seat, (self.tip_x, self.length, zc), (0.0, 1.0, 0.0)),
        }


DEFAULTS: dict[str, float] = asdict(YokeDims())


def yoke_dims(**dims: float) -> YokeDims:
    """Validated dimensions; unknown names raise :class:`InputError`."""
    unknown = sorted(set(dims) - set(DEFAULTS))
    if unknown:
        raise InputError(f"yoke: unknown dimension(s) {', '.join(unknown)} (known: {', '.join(DEFAULTS)})")
    return YokeDims(**dims)


def nominal_volumes(**dims: float) -> dict[str, float]:
    """Closed-form volume in m^3 per physical volume (material name)."""
    return yoke_dims(**dims).volumes()


def nominal_mass(densities: Mapping[str, float], **dims: float) -> dict[str, float]:
    """Closed-form mass in kg per material and ``total``.

    densities: kg/m^3 per material name (``aluminium``); the caller passes them
    (meshes does not import reference). The default yoke is 14.36 kg with
    the library's 2700 kg/m^3 (solid 40 x 40 mm bars).
    """
    volumes = nominal_volumes(**dims)
    missing = sorted(set(volumes) - set(densities))
    if missing:
        raise InputError(f"yoke nominal_mass: `densities` lacks {', '.join(missing)} (kg/m^3 per material name)")
    mass = {name: float(densities[name]) * v for name, v in volumes.items()}
    mass["total"] = sum(mass.values())
    return mass


def interface_patches(**dims: float) -> dict[str, Patch]:
    """Closed-form area (m^2), centroid (m) and outward normal of every interface patch."""
    return yoke_dims(**dims).patches()


def build_yoke(options: MeshOptions = MeshOptions(), **dims: float):
    """Mesh the yoke (call inside :func:`meshes.session.gmsh_session`); returns ``gmsh.model``.

    options: element size (default :data:`DEFAULT_SIZE`), order, hex/layers (through
             the bar height), refine (size factor in the seat blocks and at the seats).
    dims:    keyword dimensions in m, defaults in :data:`DEFAULTS` (:class:`YokeDims`).
    """
    d = yoke_dims(**dims)
    size = options.size_or(DEFAULT_SIZE)
    h_near = options.refine * size
    h = d.bar_height

    gmsh.model.add("yoke")
    occ = gmsh.model.occ
    surfaces, roles = [], []
    for role, quad in d.pieces():
        points = [occ.addPoint(x, y, 0.0) for x, y in quad]
        lines = [occ.addLine(points[k], points[(k + 1) % 4]) for k in range(4)]
        surfaces.append(occ.addPlaneSurface([occ.addCurveLoop(lines)]))
        roles.append(role)
    _, pieces = occ.fragment([(2, s) for s in surfaces], [])
    occ.synchronize()
    if any(len(p) != 1 for p in pieces):
        raise MeshError(f"yoke layout fragmented unexpectedly ({[len(p) for p in pieces]} pieces per polygon)")
    role_of = {p[0][1]: role for p, role in zip(pieces, roles)}
    sources = sorted(role_of)
    columns = extrude_layout(sources, h, options.layers if options.hex else None)
    add_physical(3, [v for v, _ in columns], MATERIAL)

    tags = {}
    for name, patch in d.patches().items():
        x, y, _ = patch.centroid
        tags[name] = entities_in_box(2, (x - d.seat_width / 2, y, 0.0), (x + d.seat_width / 2, y, h))
        add_physical(2, tags[name], name)

    if options.hex:
        transfinite_layout({s: (h_near if role_of[s] in INTERFACES else size) for s in sources})
    else:
        seats = [s for name in INTERFACES for s in tags[name]]
        set_size_field(size, near=[(seats, h_near, 2 * size)])
    generate(options)
    if options.hex:
        kinds = cell_type_counts(3)
        if set(kinds) - {"Hexahedron 8", "Hexahedron 27"}:
            raise MeshError(f"yoke: hexahedral mesh requested but gmsh made {kinds} (size {size:g} m)")
    return gmsh.model
