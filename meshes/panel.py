"""Solar-array panel: an equivalent sandwich plate with aluminium hinge brackets,
pulley flanges and a centre marker.

Coordinates (m): the plate is [0, length] x [0, width] x [0, thickness];
x runs along the hinge lines, y across them (hinge edges at y = 0 and
y = width), z through the thickness (top face z = thickness).

* Hinge brackets: aluminium tabs of the plate's thickness protruding
  ``bracket_length`` beyond each hinge edge, centred at x = length/2 -/+
  ``bracket_x`` ('a' = lower x, 'b' = higher x). Each tab's outer end face is
  its hinge seat: ``hinge_y0_a`` lies in the plane y = -bracket_length,
  ``hinge_y1_b`` in y = width + bracket_length, with outward normals -y and +y.
  The seat centroids of one edge lie on the hinge axis (parallel to x, at
  z = thickness/2).
* Pulley flanges: thin aluminium walls standing on the top face (normal
  along y, mid-plane ``flange_inset`` inboard of each hinge edge, centred at
  x = length/2 + ``flange_x``), where the cable loops attach. Their pads
  ``pulley_y0`` and ``pulley_y1`` are the wall faces towards the hinge edge.
* ``centre``: a square of side ``marker_size`` in the top face, centred at
  (length/2, width/2, thickness), the output marker in the middle of the panel.

Physical volumes: ``panel_sandwich`` (the plate, including the columns under
the centre marker and the flanges) and ``aluminium`` (brackets and flanges).

Meshes: the planar layout (plate, marker, flange footprints, tabs) is
fragmented so shared edges are conformal and extruded through the thickness;
the flanges are a second extrusion of their footprints' top faces. With
``options.hex`` the layout is meshed with quadrilaterals and the extrusion
with ``options.layers`` element layers: only hexahedra. Otherwise the same
geometry is meshed with tetrahedra; at the default size that is one element
through the thickness (performance.md's P2-tetrahedra setting).

The hexahedral layout is a tensor grid of rectangles cut along every
feature edge (block-structured, see
:func:`meshes.gmsh_tools.transfinite_layout`): feature lines run across
the whole plate, and so do the finer element sizes of the features
(brackets and marker ``refine * size``, flanges ``min(refine * size,
4 * flange_thickness)``, ``layers`` elements across a flange wall). The
tetrahedral layout is the plate fragmented by its features only, with a
size field (``refine * size`` at the interface patches, growing back to
``size`` over 2 sizes; ``min(refine * size, 4 * flange_thickness)`` in the
flanges).

Default mesh (:data:`DEFAULT_OPTIONS`, :data:`DEFAULT_SIZE`): Q2 hexahedra
with 2 layers of 0.15 m (about 30k vector DOFs); with tetrahedra 0.1 m
(about 24k). performance.md measured Q2 hexahedra with 2 layers 2-3x more
accurate per DOF than P2 tetrahedra on thin panels.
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

PLATE_MATERIAL = "panel_sandwich"
APPENDAGE_MATERIAL = "aluminium"

_TABS = ("hinge_y0_a", "hinge_y0_b", "hinge_y1_a", "hinge_y1_b")
INTERFACES = ("hinge_y0_a", "hinge_y0_b", "hinge_y1_a", "hinge_y1_b", "pulley_y0", "pulley_y1", "centre")

# Characteristic element sizes in m when options.size is None, chosen so that
# the default panel at order 2 has 20-40k vector DOFs (3 x nodes), the coarse
# model the demo solves in seconds (measured: tetrahedra 0.1 m -> 8.0k nodes,
# 24k DOFs; hexahedra 0.15 m, 2 layers -> 10.0k nodes, 30k DOFs).
DEFAULT_SIZE = {"tetrahedra": 0.1, "hexahedra": 0.15}

# Q2 hexahedra from the extruded layout with 2 layers: performance.md measured
# them 2-3x more accurate per DOF than P2 tetrahedra (one element through the
# thickness) on a thin panel, 1.4x faster at equal accuracy.
DEFAULT_OPTIONS = MeshOptions(hex=True, order=2, layers=2)


@dataclass(frozen=True)
class PanelDims:
    """Dimensions of the panel in m (see the module docstring for the coordinates)."""

    length: float = 2.2            # along x (hinge-line direction)
    width: float = 1.6             # along y (across the hinges)
    thickness: float = 0.025       # along z, equivalent sandwich thickness
    bracket_x: float = 0.7         # bracket centres at x = length/2 -/+ bracket_x
    bracket_width: float = 0.08    # bracket extent along x
    bracket_length: float = 0.06   # protrusion beyond the hinge edge, along y
    flange_x: float = 0.0          # flange centres at x = length/2 + flange_x
    flange_inset: float = 0.05     # flange mid-plane distance from its hinge edge, along y
    flange_length: float = 0.12    # along x
    flange_thickness: float = 0.005  # along y
    flange_height: float = 0.05    # above the top face, along z
    marker_size: float = 0.05      # side of the square centre marker

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or (f.name != "flange_x" and value <= 0):
                raise InputError(
                    f"panel dimension `{f.name}` = {value!r}: must be a {'finite' if f.name == 'flange_x' else 'positive'}"
                    f" length in m (default {f.default})"
                )
        L, W = self.length, self.width
        a_lo = L / 2 - self.bracket_x - self.bracket_width / 2
        if a_lo <= 0:
            raise InputError(
                f"panel: brackets at x = length/2 -/+ bracket_x = {L / 2:g} -/+ {self.bracket_x:g} m of width "
                f"{self.bracket_width:g} m stick out past the panel's ends (x = 0, {L:g}); make `bracket_x` smaller "
                f"than {L / 2 - self.bracket_width / 2:g} m"
            )
        if self.bracket_x < self.bracket_width / 2:
            raise InputError(
                f"panel: `bracket_x` = {self.bracket_x:g} m makes the two brackets of an edge overlap "
                f"(bracket_width {self.bracket_width:g} m); make it at least {self.bracket_width / 2:g} m"
            )
        fx0, fx1 = L / 2 + self.flange_x - self.flange_length / 2, L / 2 + self.flange_x + self.flange_length / 2
        if fx0 <= 0 or fx1 >= L:
            raise InputError(
                f"panel: flanges span x = [{fx0:g}, {fx1:g}] m, outside the plate [0, {L:g}]; "
                "reduce `flange_x` or `flange_length`"
            )
        if self.flange_inset - self.flange_thickness / 2 <= 0:
            raise InputError(
                f"panel: `flange_inset` = {self.flange_inset:g} m puts the flange (thickness "
                f"{self.flange_thickness:g} m) over the hinge edge; make it larger than {self.flange_thickness / 2:g} m"
            )
        m = self.marker_size / 2
        fy_hi = self.flange_inset + self.flange_thickness / 2
        if m >= L / 2 or W / 2 - m <= fy_hi:
            raise InputError(
                f"panel: the centre marker (side `marker_size` = {self.marker_size:g} m) does not fit between the "
                f"flanges (inner faces at y = {fy_hi:g} and {W - fy_hi:g} m); make it smaller or the panel wider"
            )

    # -- layout rectangles (x0, y0, x1, y1) in the plane z = 0 -----------------
    def tab(self, name: str) -> tuple[float, float, float, float]:
        """The bracket ``hinge_<edge>_<side>``."""
        _, edge, side = name.split("_")
        xc = self.length / 2 + (-self.bracket_x if side == "a" else self.bracket_x)
        y0 = -self.bracket_length if edge == "y0" else self.width
        return (xc - self.bracket_width / 2, y0, xc + self.bracket_width / 2, y0 + self.bracket_length)

    def footprint(self, edge: str) -> tuple[float, float, float, float]:
        """The flange wall's footprint on the top face at hinge edge ``edge`` (y0 or y1)."""
        xf = self.length / 2 + self.flange_x
        yc = self.flange_inset if edge == "y0" else self.width - self.flange_inset
        lf, tf = self.flange_length, self.flange_thickness
        return (xf - lf / 2, yc - tf / 2, xf + lf / 2, yc + tf / 2)

    def marker(self) -> tuple[float, float, float, float]:
        """The centre marker's square (x0, y0, x1, y1) in m in the layout plane, centred on the panel."""
        h = self.marker_size / 2
        return (self.length / 2 - h, self.width / 2 - h, self.length / 2 + h, self.width / 2 + h)

    # -- closed forms -------------------------------------------------------
    def volumes(self) -> dict[str, float]:
        """Closed-form volume in m^3 per physical volume: the plate, and the brackets plus flanges."""
        plate = self.length * self.width * self.thickness
        brackets = 4 * self.bracket_width * self.bracket_length * self.thickness
        flanges = 2 * self.flange_length * self.flange_thickness * self.flange_height
        return {PLATE_MATERIAL: plate, APPENDAGE_MATERIAL: brackets + flanges}

    def patches(self) -> dict[str, Patch]:
        """Closed-form Patch (area, centroid, outward normal) of every interface patch, by name."""
        L, W, t = self.length, self.width, self.thickness
        bl, ft, fh = self.bracket_length, self.flange_thickness, self.flange_height
        seat = self.bracket_width * t
        xa, xb, xf = L / 2 - self.bracket_x, L / 2 + self.bracket_x, L / 2 + self.flange_x
        pad = self.flange_length * fh
        return {
            "hinge_y0_a": Patch(seat, (xa, -bl, t / 2), (0.0, -1.0, 0.0)),
            "hinge_y0_b": Patch(seat, (xb, -bl, t / 2), (0.0, -1.0, 0.0)),
            "hinge_y1_a": Patch(seat, (xa, W + bl, t / 2), (0.0, 1.0, 0.0)),
            "hinge_y1_b": Patch(seat, (xb, W + bl, t / 2), (0.0, 1.0, 0.0)),
            "pulley_y0": Patch(pad, (xf, self.flange_inset - ft / 2, t + fh / 2), (0.0, -1.0, 0.0)),
            "pulley_y1": Patch(pad, (xf, W - self.flange_inset + ft / 2, t + fh / 2), (0.0, 1.0, 0.0)),
            "centre": Patch(self.marker_size**2, (L / 2, W / 2, t), (0.0, 0.0, 1.0)),
        }


DEFAULTS: dict[str, float] = asdict(PanelDims())


def panel_dims(**dims: float) -> PanelDims:
    """Validated dimensions; unknown names raise :class:`InputError`."""
    unknown = sorted(set(dims) - set(DEFAULTS))
    if unknown:
        raise InputError(f"panel: unknown dimension(s) {', '.join(unknown)} (known: {', '.join(DEFAULTS)})")
    return PanelDims(**dims)


def nominal_volumes(**dims: float) -> dict[str, float]:
    """Closed-form volume in m^3 per physical volume (material name)."""
    return panel_dims(**dims).volumes()


def nominal_mass(densities: Mapping[str, float], **dims: float) -> dict[str, float]:
    """Closed-form mass in kg per material and ``total``.

    densities: kg/m^3 per material name (``panel_sandwich``, ``aluminium``), e.g.
    ``{m: reference.materials.LIBRARY[m].rho for m in ...}``; meshes does not
    import reference (dependencies point one way), so the caller passes them.
    With the library values the default panel is 10.56 kg of sandwich
    (3 kg/m^2) and 1.46 kg of aluminium (12.02 kg in all).
    """
    volumes = nominal_volumes(**dims)
    missing = sorted(set(volumes) - set(densities))
    if missing:
        raise InputError(f"panel nominal_mass: `densities` lacks {', '.join(missing)} (kg/m^3 per material name)")
    mass = {name: float(densities[name]) * v for name, v in volumes.items()}
    mass["total"] = sum(mass.values())
    return mass


def interface_patches(**dims: float) -> dict[str, Patch]:
    """Closed-form area (m^2), centroid (m) and outward normal of every interface patch."""
    return panel_dims(**dims).patches()


def build_panel(options: MeshOptions = MeshOptions(), **dims: float):
    """Mesh the panel (call inside :func:`meshes.session.gmsh_session`); returns ``gmsh.model``.

    options: element size (default :data:`DEFAULT_SIZE` per element kind), order, hex/layers, refine
             (size factor in the brackets, the marker and at the interface patches).
    dims:    keyword dimensions in m, defaults in :data:`DEFAULTS` (:class:`PanelDims`).
    """
    d = panel_dims(**dims)
    size = options.size_or(DEFAULT_SIZE["hexahedra" if options.hex else "tetrahedra"])
    t, fh = d.thickness, d.flange_height
    h_near = options.refine * size
    # Flanges get elements of their own scale (4 thicknesses: the plate's
    # aspect at the default size) so that their local modes are resolved.
    h_flange = min(h_near, 4 * d.flange_thickness)

    gmsh.model.add("panel")
    roles = _grid_layout(d) if options.hex else _feature_layout(d)
    role_of = {s: role for role, surfaces in roles.items() for s in surfaces}
    sources = sorted(role_of)
    columns = dict(zip(sources, extrude_layout(sources, t, options.layers if options.hex else None)))
    flange_src = {edge: [columns[s][1] for s in roles[f"flange_{edge}"]] for edge in ("y0", "y1")}
    n_up = max(options.layers, math.ceil(fh / h_flange)) if options.hex else None
    flanges = {edge: [v for v, _ in extrude_layout(tops, fh, n_up)] for edge, tops in flange_src.items()}

    sandwich = [columns[s][0] for s in sources if not role_of[s].startswith("hinge")]
    aluminium = [columns[s][0] for s in sources if role_of[s].startswith("hinge")]
    add_physical(3, sandwich, PLATE_MATERIAL)
    add_physical(3, aluminium + flanges["y0"] + flanges["y1"], APPENDAGE_MATERIAL)

    tags = _interface_surfaces(d, [columns[s][1] for s in roles["centre"]])
    for name in INTERFACES:
        add_physical(2, tags[name], name)

    if options.hex:
        sizes = {s: size for s in sources}
        sizes.update({s: h_near for s in sources if role_of[s] == "centre" or role_of[s].startswith("hinge")})
        sizes.update({s: h_flange for s in sources if role_of[s].startswith("flange")})
        across = {}  # curves across the flange walls: `layers` elements, as through the plate
        for s in sources:
            if role_of[s].startswith("flange"):
                for _, c in gmsh.model.getBoundary([(2, s)], oriented=False):
                    x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, abs(c))
                    if y1 - y0 > x1 - x0:
                        across[abs(c)] = options.layers
        transfinite_layout(sizes, across)
    else:
        boxes = [
            ((x0, y0, t), (x1, y1, t + fh), h_flange)
            for x0, y0, x1, y1 in (d.footprint(edge) for edge in ("y0", "y1"))
        ]
        near = [s for name in INTERFACES for s in tags[name]]
        set_size_field(size, near=[(near, h_near, 2 * size)], boxes=boxes)
    generate(options)
    if options.hex:
        kinds = cell_type_counts(3)
        if set(kinds) - {"Hexahedron 8", "Hexahedron 27"}:
            raise MeshError(f"panel: hexahedral mesh requested but gmsh made {kinds} (size {size:g} m)")
    return gmsh.model


def _feature_layout(d: PanelDims) -> dict[str, list[int]]:
    """The plate fragmented by its features (marker, flange footprints) plus the
    bracket tabs: the fewest surfaces, for tetrahedra. {role: [surface tags]}."""
    occ = gmsh.model.occ
    rects = {"plate": (0.0, 0.0, d.length, d.width), "centre": d.marker()}
    rects.update({f"flange_{e}": d.footprint(e) for e in ("y0", "y1")})
    rects.update({name: d.tab(name) for name in _TABS})
    tags = {role: occ.addRectangle(x0, y0, 0, x1 - x0, y1 - y0) for role, (x0, y0, x1, y1) in rects.items()}
    names = list(tags)
    _, pieces = occ.fragment([(2, tags["plate"])], [(2, tags[n]) for n in names[1:]])
    occ.synchronize()
    roles = {n: [tag for _, tag in p] for n, p in zip(names[1:], pieces[1:])}
    taken = {s for surfaces in roles.values() for s in surfaces}
    roles["plate"] = [tag for _, tag in pieces[0] if tag not in taken]
    return roles


def _grid_layout(d: PanelDims) -> dict[str, list[int]]:
    """The plate cut into a tensor grid of rectangles along every feature edge,
    plus the tab cells: a block-structured layout for hexahedra. {role: [surface tags]}."""
    L, W = d.length, d.width
    feats = {"centre": d.marker(), **{f"flange_{e}": d.footprint(e) for e in ("y0", "y1")}}
    tabs = {name: d.tab(name) for name in _TABS}
    xs = _breaks([0.0, L] + [v for r in (*feats.values(), *tabs.values()) for v in (r[0], r[2])], L)
    ys = _breaks([0.0, W] + [v for r in feats.values() for v in (r[1], r[3])], W)
    rows = list(zip(ys[:-1], ys[1:])) + [(-d.bracket_length, 0.0), (W, W + d.bracket_length)]

    def inside(x, y, rect):
        return rect[0] < x < rect[2] and rect[1] < y < rect[3]

    occ = gmsh.model.occ
    cells, cell_roles = [], []
    for x0, x1 in zip(xs[:-1], xs[1:]):
        for y0, y1 in rows:
            xc, yc = (x0 + x1) / 2, (y0 + y1) / 2
            role = next((n for n, r in (*feats.items(), *tabs.items()) if inside(xc, yc, r)), None)
            if role is None and not (0 < yc < W):
                continue  # beside the tabs, outside the panel
            cells.append(occ.addRectangle(x0, y0, 0, x1 - x0, y1 - y0))
            cell_roles.append(role or "plate")
    _, pieces = occ.fragment([(2, c) for c in cells], [])
    occ.synchronize()
    roles: dict[str, list[int]] = {}
    for role, piece in zip(cell_roles, pieces):
        roles.setdefault(role, []).extend(tag for _, tag in piece)
    return roles


def _breaks(values: list[float], scale: float) -> list[float]:
    """Sorted breakpoints with coincident ones (within 1e-9 * scale) merged."""
    out: list[float] = []
    for v in sorted(values):
        if not out or v - out[-1] > 1e-9 * scale:
            out.append(v)
    return out


def _interface_surfaces(d: PanelDims, centre_tops: list[int]) -> dict[str, list[int]]:
    """Surface tags of every interface patch, found by their planes and extents."""
    t, fh = d.thickness, d.flange_height
    tags: dict[str, list[int]] = {"centre": centre_tops}
    for name in _TABS:
        x0, _, x1, _ = d.tab(name)
        y = d.patches()[name].centroid[1]
        tags[name] = entities_in_box(2, (x0, y, 0.0), (x1, y, t))
    for edge in ("y0", "y1"):
        x0, _, x1, _ = d.footprint(edge)
        y = d.patches()[f"pulley_{edge}"].centroid[1]
        tags[f"pulley_{edge}"] = entities_in_box(2, (x0, y, t), (x1, y, t + fh))
    return tags
