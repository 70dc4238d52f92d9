"""CAD parts (STEP, IGES, BREP) as body meshes: list their surfaces, mesh them with named groups.

gmsh's OpenCASCADE kernel reads the file. :func:`cad_info` lists the solids,
surfaces, curves and points with their ids (gmsh's entity tags, stable for
one file), areas or lengths and centroids, so a user can pick the patches of
the interfaces; :func:`write_cad_mesh` meshes the solids with tetrahedra at
a global size and writes a .msh whose physical groups are one volume (the
material name, default ``solid``) and the named surfaces, curves and points
given as ``NAME=ID,ID,...``: these are the interfaces and supports a body
file names (docs/cad.md).

Units: STEP and IGES coordinates are converted from the length unit the file
declares to metres (gmsh's ``Geometry.OCCTargetUnit = "M"``, always set: the
setting lives in OpenCASCADE for the whole process); BREP files declare none
and are read as metres. ``scale`` then multiplies every coordinate (a file
whose numbers are metres under a millimetre label, as gmsh writes a model
when ``Geometry.OCCTargetUnit`` was not set to "M", reads back with
``scale = 1000``).

Everything that can be checked before meshing is (missing file, extension,
size, order, group syntax, a group id the file does not have, a file with no
solid), each an :class:`InputError` naming the input, the value and the fix.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import gmsh
import numpy as np

from core.errors import InputError, MeshError
from core.files import atomic_file
from meshes.checks import MeshReport, check_model
from meshes.gmsh_tools import add_physical, set_global_size

CAD_EXTENSIONS = (".step", ".stp", ".iges", ".igs", ".brep")
GROUP_DIMS = {2: "surface", 1: "curve", 0: "point"}
MSH_FORMAT = 4.1
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class GroupSpec:
    """A physical group to create: ``name`` over the entities ``ids`` of dimension ``dim`` (2, 1 or 0)."""

    name: str
    dim: int
    ids: tuple[int, ...]


def is_cad_file(path: str) -> bool:
    """Whether ``path`` names a CAD file this module reads (by its extension)."""
    return os.fspath(path).lower().endswith(CAD_EXTENSIONS)


def parse_groups(items, dim: int = 2, option: str = "--group") -> list[GroupSpec]:
    """``["root=3", "tip=4,5"]`` -> GroupSpecs of dimension ``dim``; InputError on a bad item."""
    kind = GROUP_DIMS[dim]
    out = []
    for item in items or ():
        name, sep, ids = str(item).partition("=")
        name = name.strip()
        if not sep or not ids.strip():
            raise InputError(f"{option} {item}: give NAME={kind.upper()}_IDS, e.g. {option} root=3,4 "
                             f"(`nomo info PART.step` lists the {kind} ids)")
        if not _NAME.match(name):
            raise InputError(f"{option} {item}: the name '{name}' must start with a letter and hold only letters, "
                             "digits and _ (it becomes an interface or support name)")
        try:
            tags = tuple(int(s) for s in ids.split(","))
        except ValueError:
            raise InputError(f"{option} {item}: the ids must be whole numbers separated by commas, "
                             f"e.g. {option} {name}=3,4") from None
        if any(t <= 0 for t in tags):
            raise InputError(f"{option} {item}: {kind} ids are positive (gmsh numbers entities from 1)")
        out.append(GroupSpec(name, dim, tags))
    return out


def check_cad_inputs(path: str, size: float | None = None, order: int = 2, scale: float = 1.0) -> str:
    """The checks that need no geometry; returns the path as a str."""
    path = os.fspath(path)
    if not is_cad_file(path):
        raise InputError(f"CAD file '{path}': expected one of {', '.join(CAD_EXTENSIONS)} (STEP, IGES, BREP)")
    if not os.path.isfile(path):
        raise InputError(f"CAD file '{path}' does not exist")
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise InputError(f"--scale {scale}: a positive factor on the coordinates in m (default 1; 1000 for a "
                         "file whose metres are labelled millimetres)")
    if size is not None and not (isinstance(size, (int, float)) and math.isfinite(size) and size > 0):
        raise InputError(f"--size {size}: the element size must be a positive length in m, e.g. --size 0.01")
    if order not in (1, 2):
        raise InputError(f"--order {order}: the geometry order is 1 or 2")
    return path


def _load(path: str, scale: float) -> None:
    """Import the CAD file into the current (empty) gmsh model, in metres."""
    gmsh.option.setString("Geometry.OCCTargetUnit", "M")
    try:
        gmsh.model.occ.importShapes(path)
    except Exception as exc:  # gmsh raises a bare Exception with its last error
        raise InputError(f"CAD file '{path}' could not be read by gmsh's OpenCASCADE kernel: {exc}") from None
    if scale != 1.0:
        gmsh.model.occ.dilate(gmsh.model.occ.getEntities(), 0.0, 0.0, 0.0, scale, scale, scale)
    gmsh.model.occ.synchronize()
    if not gmsh.model.getEntities(3):
        n2 = len(gmsh.model.getEntities(2))
        raise InputError(f"CAD file '{path}' holds no solid volume ({n2} surfaces only): a body is meshed with "
                         "solid elements; export the part as a solid (closed shell), not as surfaces")


def _entity_measure(dim: int, tag: int) -> tuple[float, np.ndarray]:
    """(length/area/volume, centroid) of one entity from OpenCASCADE's mass properties; a point: (0, position)."""
    if dim == 0:
        return 0.0, np.asarray(gmsh.model.getValue(0, tag, []), dtype=float)
    return float(gmsh.model.occ.getMass(dim, tag)), np.asarray(gmsh.model.occ.getCenterOfMass(dim, tag), dtype=float)


def cad_info(path: str, scale: float = 1.0) -> dict:
    """Solids, surfaces, curves and points of a CAD file: ids, measures (m, m², m³) and centroids (m).

    Surfaces also list the solids they bound (``volumes``), so the outer faces of a part are told from
    the faces between two solids.
    """
    from meshes.session import gmsh_session

    path = check_cad_inputs(path, scale=scale)
    with gmsh_session():
        _load(path, scale)
        out = {"file": path, "scale": scale, "bounding_box_m": list(gmsh.model.getBoundingBox(-1, -1))}
        names = {3: "volumes", 2: "surfaces", 1: "curves", 0: "points"}
        key = {3: "volume_m3", 2: "area_m2", 1: "length_m", 0: None}
        for dim in (3, 2, 1, 0):
            rows = []
            for _, tag in gmsh.model.getEntities(dim):
                measure, centroid = _entity_measure(dim, tag)
                row = {"id": int(tag), "centroid_m": [float(c) for c in centroid]}
                if key[dim]:
                    row[key[dim]] = measure
                if dim == 2:
                    up, _ = gmsh.model.getAdjacencies(2, tag)
                    row["volumes"] = [int(v) for v in up]
                rows.append(row)
            out[names[dim]] = rows
    return out


def format_cad_info(info: dict) -> str:
    """The text `nomo info PART.step` prints."""
    lo, hi = info["bounding_box_m"][:3], info["bounding_box_m"][3:]
    lines = [f"{info['file']}: {len(info['volumes'])} solid(s), {len(info['surfaces'])} surfaces, "
             f"{len(info['curves'])} curves, {len(info['points'])} points (in m{_times(info['scale'])}); bounding box "
             f"({', '.join(f'{v:.6g}' for v in lo)}) .. ({', '.join(f'{v:.6g}' for v in hi)}) m"]
    for v in info["volumes"]:
        lines.append(f"  solid {v['id']}: volume {v['volume_m3']:.6g} m³, centroid {_xyz(v['centroid_m'])}")
    lines.append("  surface  area [m²]      centroid [m]                          solids")
    for s in info["surfaces"]:
        lines.append(f"  {s['id']:7d}  {s['area_m2']:<13.6g} {_xyz(s['centroid_m']):<37} "
                     f"{','.join(map(str, s['volumes']))}")
    lines.append("  curve    length [m]     centroid [m]")
    for c in info["curves"]:
        lines.append(f"  {c['id']:7d}  {c['length_m']:<13.6g} {_xyz(c['centroid_m'])}")
    lines.append("  point    position [m]")
    for p in info["points"]:
        lines.append(f"  {p['id']:7d}  {_xyz(p['centroid_m'])}")
    lines.append("name them: nomo mesh import PART --size H --group NAME=SURFACE_IDS [--curve-group NAME=CURVE_IDS] "
                 "[--point-group NAME=POINT_IDS] -o PART.msh")
    return "\n".join(lines)


def _times(scale: float) -> str:
    return "" if scale == 1.0 else f", scaled by {scale:g}"


def _xyz(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"


def _check_group_ids(path: str, groups: list[GroupSpec]) -> None:
    seen = {}
    for g in groups:
        if g.name in seen and seen[g.name] == g.dim:
            raise InputError(f"{GROUP_DIMS[g.dim]} group '{g.name}' is given twice: give all its ids in one "
                             f"NAME=ID,ID,... item")
        seen[g.name] = g.dim
        have = sorted(t for _, t in gmsh.model.getEntities(g.dim))
        missing = [t for t in g.ids if t not in have]
        if missing:
            kind = GROUP_DIMS[g.dim]
            raise InputError(f"group '{g.name}': {kind} id(s) {', '.join(map(str, missing))} do not exist in "
                             f"'{path}' ({kind} ids: {_ranges(have)}); `nomo info {path}` lists them")


def _ranges(tags) -> str:
    tags = sorted(tags)
    if not tags:
        return "none"
    parts, start, prev = [], tags[0], tags[0]
    for t in tags[1:] + [None]:
        if t is not None and t == prev + 1:
            prev = t
            continue
        parts.append(f"{start}" if start == prev else f"{start}-{prev}")
        if t is not None:
            start = prev = t
    return ", ".join(parts)


def write_cad_mesh(path: str, out: str, size: float, order: int = 2, groups=(), scale: float = 1.0,
                   volume: str = "solid") -> MeshReport:
    """Mesh the solids of CAD file ``path`` with tetrahedra of size ``size`` (m) and write ``out`` (.msh).

    ``groups``: GroupSpecs (surfaces, curves, points) that become named physical groups; ``volume``: the
    name of the physical volume of the solid (the material name a body file maps). One solid per part (an
    assembly of touching solids would need its faces fragmented to share nodes: refused with the fix).
    The mesh is checked (meshes.checks.check_model, every surface group on the boundary) and written
    atomically.
    """
    from meshes.session import gmsh_session

    path = check_cad_inputs(path, size, order, scale)
    out = Path(out)
    if out.suffix != ".msh":
        raise InputError(f"-o {out}: the mesh is written in gmsh format; give a name ending in .msh")
    if not out.parent.is_dir():
        raise InputError(f"-o {out}: folder '{out.parent}' does not exist; create it first")
    if not _NAME.match(volume):
        raise InputError(f"volume name '{volume}': must start with a letter and hold only letters, digits and _")
    groups = list(groups)
    names = [g.name for g in groups]
    if volume in names:
        raise InputError(f"group '{volume}' has the volume's name; give the group another name")
    with gmsh_session():
        _load(path, scale)
        _check_group_ids(path, groups)           # before fragmenting: the ids the user saw in `nomo info`
        solids = gmsh.model.getEntities(3)
        if len(solids) > 1:
            raise InputError(f"CAD file '{path}' holds {len(solids)} solids; nomo imports one solid part "
                             "(fuse the solids in CAD, or export them as separate parts)")
        add_physical(3, [t for _, t in solids], volume)
        for g in groups:
            add_physical(g.dim, g.ids, g.name)
        set_global_size(float(size))
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:  # gmsh raises a bare Exception
            raise MeshError(f"gmsh could not mesh '{path}' at size {size} m: {exc}; try a smaller --size or "
                            "repair the geometry") from None
        if order == 2:
            gmsh.option.setNumber("Mesh.SecondOrderIncomplete", 0)
            gmsh.model.mesh.setOrder(2)
        report = check_model(required_volumes=[volume],
                             required_surfaces=[g.name for g in groups if g.dim == 2])
        with atomic_file(out, prefix=f".{out.stem}.") as tmp:
            gmsh.option.setNumber("Mesh.MshFileVersion", MSH_FORMAT)
            gmsh.option.setNumber("Mesh.SaveAll", 0)  # only the physical groups (checked: they hold every cell)
            gmsh.write(tmp)
    return report
