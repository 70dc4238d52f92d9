"""Small gmsh utilities every builder uses: named physical groups, sizes,
local refinement at interface patches, generation at a given order.

All functions act on the current gmsh model (``gmsh.model``) inside a
:func:`meshes.session.gmsh_session`.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import NamedTuple

import gmsh

from core.errors import InputError, MeshError
from meshes.options import MeshOptions


def add_physical(dim: int, tags: Iterable[int], name: str) -> int:
    """A named physical group (gmsh 4.8 has no ``name=`` keyword: set the name after)."""
    tags = sorted(set(int(t) for t in tags))
    if not tags:
        raise MeshError(f"physical group '{name}' (dim {dim}) would be empty: no entities were found for it")
    ptag = gmsh.model.addPhysicalGroup(dim, tags)
    gmsh.model.setPhysicalName(dim, ptag, name)
    return ptag


def entities_in_box(dim: int, lo: Sequence[float], hi: Sequence[float], tol: float = 1e-6) -> list[int]:
    """Tags of the entities of dimension ``dim`` whose bounding box lies inside [lo, hi] (+ tol)."""
    found = gmsh.model.getEntitiesInBoundingBox(
        lo[0] - tol, lo[1] - tol, lo[2] - tol, hi[0] + tol, hi[1] + tol, hi[2] + tol, dim
    )
    return [tag for _, tag in found]


def set_global_size(size: float) -> None:
    """Make ``size`` (m) the maximum element size, with no minimum and no size from points, curvature or boundary."""
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)


def refine_near_surfaces(surfaces: Iterable[int], size: float, factor: float, distance: float) -> None:
    """Elements of size ``factor*size`` on the given surfaces, growing to ``size`` over ``distance``.

    Used for local refinement at interface patches (factor 1 does nothing).
    """
    surfaces = sorted(set(int(s) for s in surfaces))
    if factor >= 1.0 or not surfaces:
        return
    dist = gmsh.model.mesh.field.add("Distance")
    gmsh.model.mesh.field.setNumbers(dist, "SurfacesList" if _has_surfaces_list() else "FacesList", surfaces)
    thr = gmsh.model.mesh.field.add("Threshold")
    gmsh.model.mesh.field.setNumber(thr, "InField" if _has_in_field() else "IField", dist)
    gmsh.model.mesh.field.setNumber(thr, "SizeMin" if _has_size_min() else "LcMin", factor * size)
    gmsh.model.mesh.field.setNumber(thr, "SizeMax" if _has_size_min() else "LcMax", size)
    gmsh.model.mesh.field.setNumber(thr, "DistMin", 0.0)
    gmsh.model.mesh.field.setNumber(thr, "DistMax", distance)
    gmsh.model.mesh.field.setAsBackgroundMesh(thr)


#: the most cells a mesh may be estimated to get before meshing starts (a 3-D mesh of 2e7 quadratic cells
#: holds about 1e8 DOFs: far beyond what one machine factorises, and gmsh alone would take hours)
MAX_CELLS = 2e7
#: cells per size³ of volume: hexahedra 1; tetrahedra about 6 (a cube of edge h splits into 5-6 tets)
CELLS_PER_SIZE3 = {True: 1.0, False: 6.0}


def estimated_cells(size: float, hex: bool) -> tuple[float, float, float]:
    """(estimated cells, volume m³, largest extent m) of the current model's volumes meshed at ``size``."""
    volume = 0.0
    for dim, tag in gmsh.model.getEntities(3):
        try:
            volume += gmsh.model.occ.getMass(dim, tag)
        except Exception:  # noqa: BLE001 - a built-in-kernel entity: its bounding box bounds it
            x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(dim, tag)
            volume += (x1 - x0) * (y1 - y0) * (z1 - z0)
    x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(-1, -1)
    return CELLS_PER_SIZE3[bool(hex)] * volume / size ** 3, volume, max(x1 - x0, y1 - y0, z1 - z0)


def check_size(options: MeshOptions) -> None:
    """Before meshing: InputError when ``options.size`` would give more than MAX_CELLS cells (an estimate)."""
    if options.size is None or not gmsh.model.getEntities(3):
        return
    n, volume, extent = estimated_cells(options.size, options.hex)
    if n > MAX_CELLS:
        raise InputError(f"mesh option `size` = {options.size:g} m: about {n:.2g} cells ({volume:.3g} m³ / size³), "
                         f"more than the {MAX_CELLS:.0e} this machine can mesh and solve; give a larger size "
                         f"(e.g. size = {options.size * (n / MAX_CELLS * 100) ** (1 / 3):.3g} for about 1 % of the limit)")
    if options.size > extent:
        import warnings

        warnings.warn(f"mesh option `size` = {options.size:g} m exceeds the body's largest extent {extent:.3g} m: "
                      f"a mesh of a few cells whose shape is poor (check `nomo info`); give a size below the "
                      f"body's smallest dimension", stacklevel=2)


def generate(options: MeshOptions) -> None:
    """Generate the 3D mesh and raise it to the requested geometry order (the size checked first: check_size)."""
    check_size(options)
    if options.hex:
        gmsh.option.setNumber("Mesh.RecombineAll", 0)  # recombination is set per extruded layer
    gmsh.model.mesh.generate(3)
    if options.order == 2:
        # 27-node hexahedra / 10-node tetrahedra (DOLFINx reads both).
        gmsh.option.setNumber("Mesh.SecondOrderIncomplete", 0)
        gmsh.model.mesh.setOrder(2)


# gmsh renamed some field options between 4.8 and 4.13; the old names still work
# in 4.13 but warn, so pick the name the running gmsh knows.
def _version() -> tuple[int, int]:
    major, minor = gmsh.__version__.split(".")[:2]
    return int(major), int(minor)


def _has_surfaces_list() -> bool:
    return _version() >= (4, 11)


def _has_in_field() -> bool:
    return _version() >= (4, 11)


def _has_size_min() -> bool:
    return _version() >= (4, 11)


# --------------------------------------------------------------------------
# Layout extrusion: planar 2D layouts extruded in z (structured hexahedra or
# the same geometry for tetrahedra).
# --------------------------------------------------------------------------

class Patch(NamedTuple):
    """The closed form of an interface patch a builder tags (for checks and scenes).

    area: m^2; centroid: (x, y, z) in m; normal: outward unit normal (3,)
    """

    area: float
    centroid: tuple[float, float, float]
    normal: tuple[float, float, float]


def set_size_field(
    size: float,
    near: Sequence[tuple[Iterable[int], float, float]] = (),
    boxes: Sequence[tuple[Sequence[float], Sequence[float], float]] = (),
) -> None:
    """Background mesh size: the minimum of several size fields (all lengths in m).

    size:  the size everywhere (also the global maximum, see :func:`set_global_size`)
    near:  (surface tags, size on those surfaces, distance over which the size
           grows linearly back to ``size``): local refinement at interface patches
    boxes: (lo corner (3,), hi corner (3,), size inside): a constant size in a
           box, e.g. thin appendages that need elements of their own scale
    Entries whose size is not below ``size`` are skipped.
    """
    set_global_size(size)
    field = gmsh.model.mesh.field
    fields: list[int] = []
    for surfaces, size_near, distance in near:
        surfaces = sorted(set(int(s) for s in surfaces))
        if size_near >= size or not surfaces:
            continue
        dist = field.add("Distance")
        field.setNumbers(dist, "SurfacesList" if _has_surfaces_list() else "FacesList", surfaces)
        thr = field.add("Threshold")
        field.setNumber(thr, "InField" if _has_in_field() else "IField", dist)
        field.setNumber(thr, "SizeMin" if _has_size_min() else "LcMin", size_near)
        field.setNumber(thr, "SizeMax" if _has_size_min() else "LcMax", size)
        field.setNumber(thr, "DistMin", 0.0)
        field.setNumber(thr, "DistMax", distance)
        fields.append(thr)
    for lo, hi, size_in in boxes:
        if size_in >= size:
            continue
        box = field.add("Box")
        field.setNumber(box, "VIn", size_in)
        field.setNumber(box, "VOut", size)
        for key, value in zip(("XMin", "YMin", "ZMin", "XMax", "YMax", "ZMax"), (*lo, *hi)):
            field.setNumber(box, key, float(value))
        fields.append(box)
    if not fields:
        return
    both = field.add("Min")
    field.setNumbers(both, "FieldsList", fields)
    field.setAsBackgroundMesh(both)


def extrude_layout(surfaces: Sequence[int], height: float, layers: int | None = None) -> list[tuple[int, int]]:
    """Extrude planar surfaces (OCC) along +z by ``height`` (m); the surfaces must be conformal
    (fragmented) so that neighbouring columns share their lateral faces.

    layers: None extrudes the geometry only (mesh it with tetrahedra); an int
            also extrudes the mesh with that many recombined element layers
            (quadrilaterals on the surfaces become hexahedra).
    Returns [(volume tag, top surface tag)] in the order of ``surfaces``.
    Calls ``gmsh.model.occ.synchronize()``.
    """
    dim_tags = [(2, int(s)) for s in surfaces]
    if layers is None:
        out = gmsh.model.occ.extrude(dim_tags, 0.0, 0.0, height)
    else:
        out = gmsh.model.occ.extrude(dim_tags, 0.0, 0.0, height, numElements=[int(layers)], recombine=True)
    gmsh.model.occ.synchronize()
    # gmsh returns, per input entity: its top, the extruded volume, then the laterals.
    pairs = [(out[k][1], out[k - 1][1]) for k in range(1, len(out)) if out[k][0] == 3 and out[k - 1][0] == 2]
    if len(pairs) != len(dim_tags):
        raise MeshError(f"extrusion of {len(dim_tags)} surfaces gave {len(pairs)} volumes: unexpected output of gmsh")
    return pairs


def transfinite_layout(sizes: Mapping[int, float], min_counts: Mapping[int, int] | None = None) -> dict[int, int]:
    """Structured quadrilaterals on a planar OCC layout of four-sided surfaces (for extrusion into hexahedra).

    sizes:      {surface tag: element size in m} for every surface of the layout;
                each must have exactly four boundary curves, and neighbours must
                share whole curves (a block-structured layout without T-junctions)
    min_counts: {curve tag: least number of elements} (e.g. layers across a thin wall)

    Opposite curves of a four-sided surface need the same number of
    elements, which links curves into chains across the layout; each chain
    gets the largest count any of its curves asks for (length / size, the
    size of a curve being the smallest of its surfaces). Sets transfinite
    curves and surfaces and recombination; returns {curve tag: elements}.

    Why structured: gmsh 4.8 (Debian 12) leaves triangles after blossom
    recombination next to thin parts even when every boundary count is even,
    its full-quad options (Mesh.RecombinationAlgorithm 2, 3) leave triangles
    next to transfinite curves and abort the process on odd curves,
    Mesh.SubdivisionAlgorithm 1 splits the extruded side faces into twice the
    layers of their volumes (a non-conformal mesh), and its
    Frontal-Delaunay for quads (Mesh.Algorithm 8) segfaults on a unit
    square. Transfinite meshing behaves the same in 4.8 and 4.13.
    """
    min_counts = dict(min_counts or {})
    bounds: dict[int, list[int]] = {}
    for s in sizes:
        bounds[int(s)] = sorted({abs(c) for _, c in gmsh.model.getBoundary([(2, int(s))], oriented=False)})
        if len(bounds[int(s)]) != 4:
            raise MeshError(
                f"surface {s} has {len(bounds[int(s)])} boundary curves: a structured layout needs four-sided "
                "surfaces that share whole curves (split the layout further)"
            )
    curves = sorted({c for cs in bounds.values() for c in cs})
    ends = {c: {abs(p) for _, p in gmsh.model.getBoundary([(1, c)], oriented=False)} for c in curves}
    parent = {c: c for c in curves}

    def root(c: int) -> int:
        while parent[c] != c:
            parent[c] = parent[parent[c]]
            c = parent[c]
        return c

    h_curve = {c: float("inf") for c in curves}
    for s, cs in bounds.items():
        for a in cs:
            h_curve[a] = min(h_curve[a], float(sizes[s]))
            opposite = [b for b in cs if b != a and not (ends[a] & ends[b])]
            if len(opposite) != 1:
                raise MeshError(f"surface {s}: curve {a} has {len(opposite)} opposite curves (need a quadrilateral)")
            parent[root(a)] = root(opposite[0])
    need: dict[int, int] = {}
    for c in curves:
        length = gmsh.model.occ.getMass(1, c)
        # 1e-9: a length that is a whole multiple of the size must not get one more element
        n = max(1, math.ceil(length / h_curve[c] - 1e-9), int(min_counts.get(c, 1)))
        need[root(c)] = max(need.get(root(c), 1), n)
    counts = {c: need[root(c)] for c in curves}
    for c, n in counts.items():
        gmsh.model.mesh.setTransfiniteCurve(c, n + 1)
    for s in bounds:
        gmsh.model.mesh.setTransfiniteSurface(s)
        gmsh.model.mesh.setRecombine(2, s)
    return counts


def cell_type_counts(dim: int = 3) -> dict[str, int]:
    """{gmsh element name: count} of all elements of dimension ``dim`` in the model."""
    types, tags, _ = gmsh.model.mesh.getElements(dim)
    return {gmsh.model.mesh.getElementProperties(t)[0]: len(tg) for t, tg in zip(types, tags)}
