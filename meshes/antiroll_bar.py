"""The anti-roll bar of a car's front suspension: a bent steel rod (paper, section 4).

Our own design after the paper's description (its coordinates are not
published): a rod of circular section, diameter 19 mm, bent in space into a
U with cranked ends. Frame: x rearward, y to the car's right, z up; the
origin is the middle of the central section. Half of the bar, from the
middle outward (the other half is its mirror image in y):

* the central section along y, with the bushing seat (point 14) at
  y = bushing_spacing/2;
* bend 1 at the corner (0, centre_width/2, 0) into the crank, which rises
  by crank_rise while moving out by crank_width;
* bend 2 into the arm, which runs back (+x) over arm_length and drops by
  arm_drop to the rod end; the end seat (point 20) is the last seat_length
  of the arm.

Corners are the intersections of neighbouring straight lines (as on a
tube-bending drawing); each bend is a circular arc of radius bend_radius
tangent to both. The centre line is truly spatial: central section, crank
and arm span all three directions. Default: 1.12 m wide, arms 0.28 m.

The 20 stations (:func:`centre_line_points`) are numbered from the left
(y < 0) end: 1 and 20 the end seats (middle of the end seat), 7 and 14 the
bushing seats; 7..14 equally spaced over the central section; 15 and 17
the middles of bends 1 and 2, 16 the middle of the crank; 18 and 19 split
the arm between bend 2 and point 20 in thirds; points 1..10 mirror 20..11.

Interface patches (physical surfaces), each the rod's lateral surface over
seat_length (default 40 mm):

* ``p1``, ``p20``: the end seats, the last seat_length of each arm (where
  the drop link's eye clamps the rod end); the flat end faces are not part
  of them;
* ``p7``, ``p14``: the bushing seats, centred on points 7 and 14.

Convention: the reference point of an interface is its patch centroid. A
whole cylinder's lateral surface has its centroid on the axis at the
middle, so each patch's centroid lies at its point (within the chordal
error of the mesh: well under a millimetre).

Meshing: the section disk is swept along the centre line by a chain of
OCC extrusions (straights) and revolutions (bends), every sweep carrying
ceil(length/size) element layers. With ``options.hex`` the disk is an
O-grid (a square core of half-side r/2 and four curved blocks,
transfinite, all quadrilaterals: max(2, ceil(pi r/2 / size)) cells per
quarter circle) and the layers are recombined: hexahedra only. Otherwise
the disk is triangulated at ``size`` and each layer of prisms is split into
tetrahedra. Swept rather than free (Delaunay) tetrahedra because free
10-node tetrahedra of this rod came out inverted after curving (worst
scaled Jacobian -0.001 at size d/4, +0.003 at d/2: flat tetrahedra with all
four corners on the curved surface); swept ones stay above 0.3 at every
size tried (d to d/8). ``options.refine`` is therefore not used: the mesh
is uniform along the rod, refine it with ``size``. Default size
diameter/2: 10,585 nodes (32k DOFs) as 10-node tetrahedra, 20,805 nodes
(62k DOFs) as 27-node hexahedra.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import gmsh
import numpy as np

from core.errors import InputError, MeshError
from meshes.gmsh_tools import add_physical, generate, set_global_size
from meshes.options import MeshOptions

INTERFACES = ("p1", "p7", "p14", "p20")

DEFAULTS = {
    "diameter": 0.019,          # m, rod section (the paper's)
    "bend_radius": 0.065,       # m, centre-line radius of every bend (3.4 diameters)
    "centre_width": 0.90,       # m, between the corners of the two bends 1
    "bushing_spacing": 0.72,    # m, between the bushing seats (points 7 and 14)
    "crank_width": 0.10,        # m, outward (y) run of each crank
    "crank_rise": 0.08,         # m, rise (z) of each crank
    "arm_length": 0.28,         # m, rearward (x) run of each arm, corner of bend 2 to rod end
    # Negative: the arms rise 150 mm to the rod ends. That lever (crank rise + arm rise = 0.23 m
    # above the bar's axis) is what lets load case 3's "x at point 1" hold the bar's roll about
    # y. Measured on load case 3 (1000 N): arms dropping 30 mm gave a linear tip rotation of
    # 1.05 rad; rising 50 mm, a nonlinear path that lost stability at 490 N; rising 150 mm,
    # a converged nonlinear solution (uz = -139 mm, rotation 0.45 rad) with model A 31 % and
    # model B 6 % off it, the pattern of the paper's Table 2 (44 % and 4 %).
    "arm_drop": -0.15,          # m, drop (-z) of each arm over its length (negative: rises)
    "seat_length": 0.04,        # m, length of every interface patch along the rod
    "material": "steel",
}


@dataclass(frozen=True)
class Segment:
    """A piece of the centre line: a straight ("line") or a circular arc ("arc"); lengths in m.

    start, end: (3,) end points; t_start, t_end: (3,) unit tangents there.
    Arcs: centre (3,), axis (3,) (unit, right-handed from t_start to
    t_end), angle in rad, radius. patch: the interface it carries, or None.
    """

    kind: str
    start: np.ndarray
    end: np.ndarray
    t_start: np.ndarray
    t_end: np.ndarray
    length: float
    centre: np.ndarray | None = None
    axis: np.ndarray | None = None
    angle: float = 0.0
    radius: float = 0.0
    patch: str | None = None

    def at(self, s: float) -> np.ndarray:
        """The point (3,) at arc length s in [0, length] from the start."""
        if self.kind == "line":
            return self.start + s * self.t_start
        phi = s / self.radius
        return self.centre + _rotate(self.start - self.centre, self.axis, phi)


@dataclass(frozen=True)
class CentreLine:
    """The bar's centre line from the left rod end to the right one.

    segments: the straights and arcs in order; points: (20, 3) stations in m;
    length: total length in m.
    """

    segments: tuple[Segment, ...]
    points: np.ndarray

    @property
    def length(self) -> float:
        """Total length of the centre line in m: the sum of its segments' lengths."""
        return float(sum(s.length for s in self.segments))


def centre_line(**dims) -> CentreLine:
    """The centre line for the given dimensions (see :data:`DEFAULTS`; lengths in m)."""
    d = _check_dims(dims)
    r_b, seat = d["bend_radius"], d["seat_length"]
    right = [
        np.array([0.0, d["centre_width"] / 2, 0.0]),
        np.array([0.0, d["centre_width"] / 2 + d["crank_width"], d["crank_rise"]]),
        np.array([d["arm_length"], d["centre_width"] / 2 + d["crank_width"], d["crank_rise"] - d["arm_drop"]]),
    ]
    mirror = np.array([1.0, -1.0, 1.0])
    corners = [right[2] * mirror, right[1] * mirror, right[0] * mirror, *right]  # left end .. right end

    # Straight runs between corners, shortened by the tangent lengths R tan(theta/2) of the bends.
    runs, bends = [], []
    for k in range(1, len(corners) - 1):
        t_in = _unit(corners[k] - corners[k - 1])
        t_out = _unit(corners[k + 1] - corners[k])
        theta = math.acos(max(-1.0, min(1.0, float(t_in @ t_out))))
        bends.append((corners[k], t_in, t_out, theta, r_b * math.tan(theta / 2)))
    names = ["left arm", "left crank", "central section", "right crank", "right arm"]
    for k in range(len(corners) - 1):
        trim_start = bends[k - 1][4] if k > 0 else 0.0
        trim_end = bends[k][4] if k < len(bends) else 0.0
        length = float(np.linalg.norm(corners[k + 1] - corners[k])) - trim_start - trim_end
        t = _unit(corners[k + 1] - corners[k])
        runs.append((corners[k] + trim_start * t, t, length))
        if length < -1e-12:
            raise InputError(
                f"antiroll_bar: the {names[k]} is shorter than its bends need ({length + trim_start + trim_end:.4g} m "
                f"between corners, {trim_start + trim_end:.4g} m taken by bends of radius {r_b:g} m); "
                "lengthen it or reduce `bend_radius`"
            )
    half_centre = runs[2][2] / 2
    if d["bushing_spacing"] / 2 + seat / 2 > half_centre + 1e-12:
        raise InputError(
            f"antiroll_bar: `bushing_spacing` = {d['bushing_spacing']!r}: the bushing seats (length {seat:g} m) must lie "
            f"on the straight central section, |y| <= {half_centre:.4g} m; reduce it or increase `centre_width`"
        )
    for k, side in ((0, "left"), (4, "right")):
        if runs[k][2] < seat - 1e-12:
            raise InputError(
                f"antiroll_bar: the {side} arm's straight ({runs[k][2]:.4g} m after bend 2) is shorter than "
                f"`seat_length` = {seat!r}; increase `arm_length` or reduce `seat_length`/`bend_radius`"
            )

    # Split the runs at the patch boundaries and join them with the arcs.
    y7, y14 = -d["bushing_spacing"] / 2, d["bushing_spacing"] / 2
    c0 = runs[2][0]
    cuts = {
        0: [(0.0, seat, "p1"), (seat, runs[0][2], None)],
        2: [(0.0, y7 - seat / 2 - c0[1], None), (y7 - seat / 2 - c0[1], y7 + seat / 2 - c0[1], "p7"),
            (y7 + seat / 2 - c0[1], y14 - seat / 2 - c0[1], None),
            (y14 - seat / 2 - c0[1], y14 + seat / 2 - c0[1], "p14"), (y14 + seat / 2 - c0[1], runs[2][2], None)],
        4: [(0.0, runs[4][2] - seat, None), (runs[4][2] - seat, runs[4][2], "p20")],
    }
    segments: list[Segment] = []
    for k, (start, t, length) in enumerate(runs):
        for a, b, patch in cuts.get(k, [(0.0, length, None)]):
            if b - a > 1e-12:
                segments.append(Segment("line", start + a * t, start + b * t, t, t, b - a, patch=patch))
        if k < len(bends):
            corner, t_in, t_out, theta, trim = bends[k]
            if theta > 1e-9:
                p0 = corner - trim * t_in
                normal = _unit(t_out - (t_in @ t_out) * t_in)
                axis = _unit(np.cross(t_in, t_out))
                segments.append(Segment("arc", p0, corner + trim * t_out, t_in, t_out, r_b * theta,
                                        centre=p0 + r_b * normal, axis=axis, angle=theta, radius=r_b))

    points = _stations(runs, bends, d)
    return CentreLine(tuple(segments), points)


def centre_line_points(**dims) -> np.ndarray:
    """The 20 stations (20, 3) in m along the centre line (row k-1 is point k; see the module docstring)."""
    return centre_line(**dims).points


def build_antiroll_bar(options: MeshOptions = MeshOptions(), **dims) -> gmsh.model:
    """Mesh the anti-roll bar (dimensions: :data:`DEFAULTS`, in m); call inside ``gmsh_session()``.

    Physical volume: ``material`` (default steel); physical surfaces:
    :data:`INTERFACES`. Default size diameter/2; ``options.hex`` gives
    hexahedra, else tetrahedra; ``options.layers`` and ``options.refine``
    are not used (the sweep sets the layers from ``size``).
    """
    d = _check_dims(dims)
    line = centre_line(**d)
    r = d["diameter"] / 2
    size = options.size_or(d["diameter"] / 2)
    gmsh.model.add("antiroll_bar")
    occ = gmsh.model.occ
    first = line.segments[0]
    if options.hex:
        n_quarter = max(2, _divisions(math.pi * r / 2, size))
        n_radial = max(1, _divisions(r / 2, size))
        current = _ogrid_section(first.start, first.t_start, r, n_quarter, n_radial)
    else:
        current = _disk_section(first.start, first.t_start, r)
    base = list(current)

    patch_volumes: dict[str, list[int]] = {}
    volumes: list[int] = []
    for seg in line.segments:
        mesh_kw = {"numElements": [_divisions(seg.length, size)], "recombine": bool(options.hex)}
        dim_tags = [(2, s) for s in current]
        if seg.kind == "line":
            dx, dy, dz = (seg.end - seg.start).tolist()
            out = occ.extrude(dim_tags, dx, dy, dz, **mesh_kw)
        else:
            out = occ.revolve(dim_tags, *seg.centre.tolist(), *seg.axis.tolist(), seg.angle, **mesh_kw)
        # gmsh returns, per swept surface: its top, the swept volume, then the laterals.
        pairs = [(out[k - 1][1], out[k][1]) for k in range(1, len(out)) if out[k][0] == 3 and out[k - 1][0] == 2]
        if len(pairs) != len(current):
            raise MeshError(f"sweep of {len(current)} section surfaces gave {len(pairs)} volumes: unexpected gmsh output")
        current = [top for top, _ in pairs]
        volumes.extend(v for _, v in pairs)
        if seg.patch:
            patch_volumes[seg.patch] = [v for _, v in pairs]
    occ.synchronize()
    _check_section_at(current, line.segments[-1].end, r)

    set_global_size(size)
    if options.hex:
        for s in base:
            gmsh.model.mesh.setTransfiniteSurface(s)
            gmsh.model.mesh.setRecombine(2, s)

    add_physical(3, volumes, d["material"])
    outer = {t for _, t in gmsh.model.getBoundary([(3, v) for v in volumes], combined=True, oriented=False)}
    caps = set(base) | set(current)
    patches = {}
    for name in INTERFACES:
        faces = {abs(t) for _, t in gmsh.model.getBoundary([(3, v) for v in patch_volumes[name]],
                                                          combined=False, oriented=False)}
        patches[name] = sorted((faces & outer) - caps)
        add_physical(2, patches[name], name)
    generate(options)
    return gmsh.model


# -- internals ----------------------------------------------------------------


def _ogrid_section(centre, normal, r, n_quarter, n_radial):
    """An O-grid disk of radius r at ``centre`` normal to ``normal``: square core (half-side r/2)
    and four blocks out to the circle, transfinite (n_quarter cells per quarter, n_radial
    across the ring). Returns the surface tags (core first)."""
    occ = gmsh.model.occ
    e1, e2 = _frame(normal)
    h = r / 2

    def point(x, y):
        return occ.addPoint(*(centre + x * e1 + y * e2).tolist())

    c = point(0.0, 0.0)
    signs = [(1, 1), (-1, 1), (-1, -1), (1, -1)]
    square = [point(sx * h, sy * h) for sx, sy in signs]
    rim = [point(sx * r / math.sqrt(2), sy * r / math.sqrt(2)) for sx, sy in signs]
    sides = [occ.addLine(square[k], square[(k + 1) % 4]) for k in range(4)]
    arcs = [occ.addCircleArc(rim[k], c, rim[(k + 1) % 4]) for k in range(4)]
    spokes = [occ.addLine(square[k], rim[k]) for k in range(4)]
    core = occ.addPlaneSurface([occ.addCurveLoop(sides)])
    blocks = [occ.addPlaneSurface([occ.addCurveLoop([sides[k], spokes[(k + 1) % 4], -arcs[k], -spokes[k]])])
              for k in range(4)]
    occ.remove([(0, c)])
    occ.synchronize()
    for curve in sides + arcs:
        gmsh.model.mesh.setTransfiniteCurve(curve, n_quarter + 1)
    for curve in spokes:
        gmsh.model.mesh.setTransfiniteCurve(curve, n_radial + 1)
    return [core, *blocks]


def _disk_section(centre, normal, r):
    """A disk of radius r at ``centre`` normal to ``normal`` (four quarter arcs). Returns [surface tag]."""
    occ = gmsh.model.occ
    e1, e2 = _frame(normal)
    c = occ.addPoint(*centre.tolist())
    rim = [occ.addPoint(*(centre + r * (math.cos(a) * e1 + math.sin(a) * e2)).tolist())
           for a in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)]
    arcs = [occ.addCircleArc(rim[k], c, rim[(k + 1) % 4]) for k in range(4)]
    disk = occ.addPlaneSurface([occ.addCurveLoop(arcs)])
    occ.remove([(0, c)])
    return [disk]


def _check_section_at(surfaces, point, r):
    """The swept section must end where the centre line ends (catches a wrong sweep direction)."""
    area, first = 0.0, np.zeros(3)
    for s in surfaces:
        a = gmsh.model.occ.getMass(2, s)
        area += a
        first += a * np.asarray(gmsh.model.occ.getCenterOfMass(2, s))
    miss = float(np.linalg.norm(first / area - point))
    if miss > 1e-6 * max(1.0, r) or abs(area - math.pi * r * r) > 1e-6 * math.pi * r * r:
        raise MeshError(f"swept section ends {miss:.3g} m from the centre line's end (area {area:.6g} m^2): "
                        "the sweep went wrong")


def _stations(runs, bends, d) -> np.ndarray:
    """The 20 points: the right half from the middle outward (11..20), mirrored for 10..1.

    runs: (start, unit tangent, length) of the five straights, left arm first;
    bends: (corner, t_in, t_out, angle, tangent length) of the four bends.
    """
    r_b, half = d["bend_radius"], d["bushing_spacing"] / 2

    def bend_middle(bend):
        corner, t_in, t_out, theta, trim = bend
        if theta <= 1e-9:
            return corner
        p0 = corner - trim * t_in
        centre = p0 + r_b * _unit(t_out - (t_in @ t_out) * t_in)
        return centre + _rotate(p0 - centre, _unit(np.cross(t_in, t_out)), theta / 2)

    crank_start, crank_t, crank_len = runs[3]
    arm_start, arm_t, arm_len = runs[4]
    p20 = arm_start + (arm_len - d["seat_length"] / 2) * arm_t
    right = [np.array([0.0, half * (2 * j - 1) / 7, 0.0]) for j in range(1, 5)]  # 11..14
    right += [bend_middle(bends[2]), crank_start + crank_len / 2 * crank_t, bend_middle(bends[3])]  # 15..17
    right += [arm_start + f * (p20 - arm_start) for f in (1 / 3, 2 / 3)] + [p20]  # 18..20
    right = np.array(right)
    out = np.vstack([right[::-1] * np.array([1.0, -1.0, 1.0]), right])
    out.setflags(write=False)
    return out


def _check_dims(dims: dict) -> dict:
    unknown = sorted(set(dims) - set(DEFAULTS))
    if unknown:
        raise InputError(
            f"antiroll_bar: unknown dimension(s) {', '.join(unknown)}; dimensions: {', '.join(DEFAULTS)}"
        )
    d = dict(DEFAULTS, **dims)
    for key, value in d.items():
        if key == "material":
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"antiroll_bar: `{key}` = {value!r}: must be a length in m (default {DEFAULTS[key]})")
        d[key] = float(value)
        if key not in ("arm_drop", "crank_rise", "crank_width") and value <= 0:
            raise InputError(f"antiroll_bar: `{key}` = {value!r}: must be a positive length in m (default {DEFAULTS[key]})")
    if d["bend_radius"] < d["diameter"]:
        raise InputError(
            f"antiroll_bar: `bend_radius` = {d['bend_radius']!r} is below the diameter {d['diameter']:g} m; "
            "bent bars use 3-4 diameters (default 0.065 m for 19 mm)"
        )
    if abs(d["arm_drop"]) >= d["arm_length"]:
        raise InputError(f"antiroll_bar: `arm_drop` = {d['arm_drop']!r}: must be smaller than `arm_length` "
                         f"({d['arm_length']:g} m): the arm runs back, slightly down or up")
    if d["crank_width"] < 0:
        raise InputError(f"antiroll_bar: `crank_width` = {d['crank_width']!r}: must be >= 0 (outward run of the crank)")
    if math.hypot(d["crank_width"], d["crank_rise"]) < 1e-3 * d["diameter"]:
        raise InputError("antiroll_bar: `crank_width` and `crank_rise` are both 0: the crank needs a length "
                         f"(defaults {DEFAULTS['crank_width']} and {DEFAULTS['crank_rise']} m)")
    material = d["material"]
    if not isinstance(material, str) or not material.replace("_", "").isalnum() or not material[:1].isalpha():
        raise InputError(f"antiroll_bar: `material` = {material!r}: must be a library material name (e.g. steel)")
    return d


def _divisions(extent: float, size: float) -> int:
    return max(1, math.ceil(extent / size - 1e-9))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _frame(normal) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to ``normal``."""
    n = _unit(normal)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = _unit(np.cross(helper, n))
    return e1, np.cross(n, e1)


def _rotate(v, axis, phi) -> np.ndarray:
    """Rodrigues: v rotated by phi (rad) about the unit ``axis``."""
    return v * math.cos(phi) + np.cross(axis, v) * math.sin(phi) + axis * (axis @ v) * (1 - math.cos(phi))


ANTIROLL_POINTS = centre_line_points()
"""The 20 stations (20, 3) in m of the default bar (row k-1 is point k)."""
