"""Checks a generated mesh must pass before anything downstream reads it.

:func:`check_model` inspects the current gmsh model (inside a
:func:`meshes.session.gmsh_session`) and raises :class:`MeshError` naming
what is wrong; :func:`check_msh_file` does the same for a file. A passing
mesh has, in this order of checks:

1. every required physical volume and surface (the message lists those present);
2. 3D elements, all of one cell type and order (DOLFINx meshes hold one type);
3. no empty physical group, every physical volume named, every 3D element in
   exactly one physical volume (elements outside are dropped when the .msh
   is written with only the physical groups);
4. no inverted or degenerate cell: the worst scaled Jacobian (below) is at
   least ``min_quality``;
5. every face of every physical surface on the boundary of the volume mesh:
   a face of exactly one cell (two cells: interior; none: not on the mesh).

Quality measure, "scaled Jacobian": det J / (|J[:,0]| |J[:,1]| |J[:,2]|)
for the Jacobian J of the element map, evaluated at the corner nodes and
the Gauss points (degree 2) of every cell, minimum over those points; it is
normalised so that a cube and a regular tetrahedron score 1 (tetrahedra
are multiplied by sqrt(2), since gmsh's reference tetrahedron is the unit
right one). Inverted cells score <= 0; the default threshold 1e-3 flags
cells about a thousand times flatter than they are wide, whose stiffness
matrices lose three or more digits.

:func:`group_measure` and :func:`group_centroid` integrate over a physical
group (volume in m^3 or area in m^2, centroid in m).
"""
from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field

import gmsh
import numpy as np

from core.errors import InputError, MeshError

QUALITY_MEASURE = "scaled Jacobian"
DEFAULT_MIN_QUALITY = 1e-3
#: below this worst scaled Jacobian a mesh is accepted with a warning: the element stiffness of a cell of
#: quality q is conditioned about 1/q² worse than a well-shaped cell's (400× at 0.05), and curved (order-2)
#: cells this distorted can defeat the pull-back of point evaluation and XDMF output
POOR_QUALITY = 0.05


def quality_warning(report, source: str = "mesh") -> str | None:
    """The warning for a mesh whose worst cell is poor (below POOR_QUALITY but accepted), else None."""
    worst = getattr(report, "worst_quality", float("nan"))
    if not worst < POOR_QUALITY:
        return None
    return (f"{source}: poorly shaped cells: worst {QUALITY_MEASURE} {worst:.3g} (below {POOR_QUALITY:g}); results "
            "there are less accurate and curved cells may fail in output: remesh with a smaller size, or order 1")


@dataclass(frozen=True)
class MeshReport:
    """What a checked mesh holds.

    n_nodes:          nodes of the 3D cells (what DOLFINx reads)
    n_cells:          3D cells
    cell_type:        "tetrahedron", "hexahedron", "prism" or "pyramid"
    order:            geometry order of the cells (1 or 2)
    volumes:          {name: (physical tag, number of cells)}
    surfaces:         {name: (physical tag, number of faces)}
    worst_quality:    minimum of ``quality_measure`` over all cells
    quality_measure:  the measure's name ("scaled Jacobian", see the module docstring)
    """

    n_nodes: int
    n_cells: int
    cell_type: str
    order: int
    volumes: dict[str, tuple[int, int]] = field(default_factory=dict)
    surfaces: dict[str, tuple[int, int]] = field(default_factory=dict)
    worst_quality: float = float("nan")
    quality_measure: str = QUALITY_MEASURE

    def summary(self) -> str:
        """One line: cells, type, order, nodes, volumes and surfaces with their counts, worst quality."""
        vols = ", ".join(f"{k} ({n} cells)" for k, (_, n) in self.volumes.items())
        surfs = ", ".join(f"{k} ({n})" for k, (_, n) in self.surfaces.items())
        return (
            f"{self.n_cells} {self.cell_type} cells of order {self.order}, {self.n_nodes} nodes; "
            f"volumes: {vols}; surfaces: {surfs}; worst {self.quality_measure} {self.worst_quality:.3g}"
        )


def check_model(
    required_volumes: Iterable[str] = (),
    required_surfaces: Iterable[str] = (),
    min_quality: float = DEFAULT_MIN_QUALITY,
) -> MeshReport:
    """Check the current gmsh model's mesh; raise MeshError naming the first problem found.

    required_volumes / required_surfaces: names of physical groups of
    dimension 3 / 2 that must exist. min_quality: the smallest scaled
    Jacobian accepted (dimensionless, in (0, 1]).
    """
    if not (0 < min_quality <= 1):
        raise InputError(f"`min_quality` = {min_quality!r}: must lie in (0, 1] (default {DEFAULT_MIN_QUALITY})")
    groups = _physical_groups()
    _check_required(groups, 3, "volume", required_volumes)
    _check_required(groups, 2, "surface", required_surfaces)

    cell_types = [int(t) for t in gmsh.model.mesh.getElementTypes(3)]
    if not cell_types:
        raise MeshError(
            f"mesh has no 3D elements (element dimensions present: {_dims_present()}); "
            "generate the volume mesh (gmsh.model.mesh.generate(3)) before checking or writing"
        )
    props = {t: gmsh.model.mesh.getElementProperties(t) for t in cell_types}
    if len(cell_types) > 1:
        counts = ", ".join(sorted(f"{props[t][0]}: {len(gmsh.model.mesh.getElementsByType(t)[0])}" for t in cell_types))
        raise MeshError(
            f"mesh mixes cell types ({counts}); DOLFINx needs one cell type and order: "
            "with hexahedra recombine every surface and extruded layer (no prisms/tetrahedra left), "
            "else mesh with tetrahedra only"
        )
    (ctype,) = cell_types
    name, _, order, _, _, _ = props[ctype]
    cell_tags, cell_nodes = gmsh.model.mesh.getElementsByType(ctype)
    n_cells = len(cell_tags)

    volumes = _check_groups(groups, 3, n_cells)
    surfaces = {n: v for (d, n), v in _group_counts(groups, 2).items()}
    _check_nonempty(surfaces, "surface")

    worst, where = _worst_quality()
    if not worst >= min_quality:
        tag, point = where
        kind = "inverted" if worst <= 0 else "degenerate"
        raise MeshError(
            f"{kind} cell: element {tag} has {QUALITY_MEASURE} {worst:.3g} at "
            f"({point[0]:.6g}, {point[1]:.6g}, {point[2]:.6g}) m (threshold {min_quality:g}; "
            "<= 0 means inverted); remesh with a smaller size or fix the geometry there"
        )

    _check_boundary_patches(groups, cell_types)
    return MeshReport(
        n_nodes=int(np.unique(cell_nodes).size),
        n_cells=n_cells,
        cell_type=name.split()[0].lower(),
        order=int(order),
        volumes=volumes,
        surfaces=surfaces,
        worst_quality=float(worst),
    )


def check_msh_file(
    path: str | os.PathLike,
    required_volumes: Iterable[str] = (),
    required_surfaces: Iterable[str] = (),
    min_quality: float = DEFAULT_MIN_QUALITY,
) -> MeshReport:
    """Open a .msh file in its own gmsh session and run :func:`check_model` on it."""
    from meshes.session import gmsh_session

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError(f"mesh file '{path}' does not exist (write one with `nomo mesh NAME -o {path}`)")
    if not path.endswith(".msh"):
        raise InputError(f"mesh file '{path}': expected a gmsh .msh file (name ending in .msh)")
    with gmsh_session():
        try:
            gmsh.open(path)
        except Exception as exc:  # gmsh raises a bare Exception with its last error
            raise MeshError(f"mesh file '{path}' could not be read as a gmsh mesh: {exc}") from None
        if len(gmsh.model.mesh.getElementTypes()) == 0:
            raise MeshError(f"mesh file '{path}' holds no mesh elements: is it a gmsh .msh file with a mesh?")
        return check_model(required_volumes, required_surfaces, min_quality)


def group_measure(dim: int, name: str) -> float:
    """Volume (dim 3, m^3) or area (dim 2, m^2) of the named physical group, by Gauss quadrature."""
    return _integrate(dim, name)[0]


def group_centroid(dim: int, name: str) -> np.ndarray:
    """Centroid (3,) in m of the named physical group (volume- or area-weighted)."""
    measure, first = _integrate(dim, name)
    return first / measure


# -- internals ----------------------------------------------------------------


def _physical_groups() -> dict[tuple[int, str], int]:
    """{(dim, name): tag} of the physical groups of dimension 2 and 3; unnamed ones as '#tag'."""
    out = {}
    for dim, tag in gmsh.model.getPhysicalGroups():
        if dim in (2, 3):
            out[(dim, gmsh.model.getPhysicalName(dim, tag) or f"#{tag}")] = tag
    return out


def _check_required(groups, dim: int, kind: str, required: Iterable[str]) -> None:
    required = [required] if isinstance(required, str) else list(required)
    missing = [n for n in required if (dim, n) not in groups]
    if missing:
        present = ", ".join(sorted(n for d, n in groups if d == dim)) or "none"
        raise MeshError(
            f"mesh lacks the physical {kind}(s) {', '.join(repr(m) for m in missing)} "
            f"(physical {kind}s present: {present}); the builder must tag them"
        )


def _group_counts(groups, dim: int) -> dict[tuple[int, str], tuple[int, int]]:
    out = {}
    for (d, name), tag in groups.items():
        if d != dim:
            continue
        n = 0
        for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
            _, tags, _ = gmsh.model.mesh.getElements(dim, int(entity))
            n += sum(len(t) for t in tags)
        out[(d, name)] = (int(tag), n)
    return out


def _check_nonempty(counts: dict[str, tuple[int, int]], kind: str) -> None:
    empty = [n for n, (_, k) in counts.items() if k == 0]
    if empty:
        raise MeshError(
            f"physical {kind}(s) {', '.join(repr(n) for n in empty)} hold no mesh elements; "
            f"tag {kind}s that are meshed (entities of the generated mesh) or remove the group"
        )


def _check_groups(groups, dim: int, n_cells: int) -> dict[str, tuple[int, int]]:
    counts = {n: v for (d, n), v in _group_counts(groups, dim).items()}
    if not counts:
        raise MeshError(
            "mesh has no physical volume: tag each material's volumes as a physical volume "
            "named after the material (e.g. 'steel')"
        )
    unnamed = [n for n in counts if n.startswith("#")]
    if unnamed:
        raise MeshError(
            f"physical volume(s) {', '.join(unnamed)} have no name; name each after its material "
            "(meshes.gmsh_tools.add_physical)"
        )
    _check_nonempty(counts, "volume")
    in_groups = []
    for (d, _), tag in groups.items():
        if d == dim:
            in_groups.extend(int(e) for e in gmsh.model.getEntitiesForPhysicalGroup(dim, tag))
    unique = set(in_groups)
    if len(unique) < len(in_groups):
        raise MeshError("a volume entity belongs to two physical volumes; each cell needs exactly one material")
    covered = sum(sum(len(t) for t in gmsh.model.mesh.getElements(dim, e)[1]) for e in unique)
    if covered != n_cells:
        raise MeshError(
            f"{n_cells - covered} of {n_cells} 3D elements lie in no physical volume (they would be "
            "dropped from the .msh); add their volumes to a material's physical volume"
        )
    return counts


def _worst_quality() -> tuple[float, tuple[int, np.ndarray]]:
    worst, where = math.inf, (0, np.zeros(3))
    for _, entity in gmsh.model.getEntities(3):
        for etype in gmsh.model.mesh.getElementTypes(3, entity):
            name, _, _, _, local, n_primary = gmsh.model.mesh.getElementProperties(etype)
            gauss, _ = gmsh.model.mesh.getIntegrationPoints(etype, "Gauss2")
            points = np.concatenate([np.asarray(local)[: 3 * n_primary], np.asarray(gauss)])
            n_pts = len(points) // 3
            tags, _ = gmsh.model.mesh.getElementsByType(etype, entity)
            if len(tags) == 0:
                continue
            jac, det, coord = gmsh.model.mesh.getJacobians(etype, points, entity)
            # gmsh returns J by columns: rows of this (…, 3, 3) array are dx/du, dx/dv, dx/dw.
            cols = np.asarray(jac).reshape(len(tags), n_pts, 3, 3)
            det = np.asarray(det).reshape(len(tags), n_pts)
            norms = np.prod(np.linalg.norm(cols, axis=3), axis=2)
            scaled = det / np.where(norms > 0, norms, np.inf)
            if name.startswith("Tetrahedron"):
                scaled = scaled * math.sqrt(2.0)
            flat = int(np.argmin(scaled))
            if scaled.flat[flat] < worst:
                e, p = divmod(flat, n_pts)
                worst = float(scaled.flat[flat])
                where = (int(tags[e]), np.asarray(coord).reshape(len(tags), n_pts, 3)[e, p])
    return worst, where


def _check_boundary_patches(groups, cell_types: list[int]) -> None:
    """Count, for each face of each physical surface, the 3D cells it bounds (must be 1)."""
    cell_faces: dict[int, list[np.ndarray]] = {3: [], 4: []}
    for ctype in cell_types:
        name = gmsh.model.mesh.getElementProperties(ctype)[0]
        for k in _face_sizes(name):
            nodes = gmsh.model.mesh.getElementFaceNodes(ctype, k, -1, True)
            cell_faces[k].append(np.sort(np.asarray(nodes, dtype=np.int64).reshape(-1, k), axis=1))
    problems = []
    for (d, name), tag in groups.items():
        if d != 2:
            continue
        patch: dict[int, list[np.ndarray]] = {3: [], 4: []}
        for entity in gmsh.model.getEntitiesForPhysicalGroup(2, tag):
            for etype in gmsh.model.mesh.getElementTypes(2, int(entity)):
                _, _, _, _, _, n_primary = gmsh.model.mesh.getElementProperties(etype)
                tags, nodes = gmsh.model.mesh.getElementsByType(etype, int(entity))
                if len(tags) == 0:
                    continue
                rows = np.asarray(nodes, dtype=np.int64).reshape(len(tags), -1)
                patch[n_primary].append(np.sort(rows[:, :n_primary], axis=1))
        interior = outside = total = 0
        for k in (3, 4):
            if not patch[k]:
                continue
            faces = np.concatenate(patch[k])
            total += len(faces)
            counts = _face_use(np.concatenate(cell_faces[k]) if cell_faces[k] else np.empty((0, k), np.int64), faces)
            interior += int(np.count_nonzero(counts >= 2))
            outside += int(np.count_nonzero(counts == 0))
        if interior:
            problems.append(f"'{name}': {interior} of {total} faces are interior (shared by two cells)")
        if outside:
            problems.append(f"'{name}': {outside} of {total} faces are no face of any cell")
    if problems:
        raise MeshError(
            "interface patches must lie on the body's boundary: " + "; ".join(problems)
            + "; tag only outer faces of the volume (after fragmenting, pick the faces bounding one volume)"
        )


def _face_sizes(cell_name: str) -> tuple[int, ...]:
    family = cell_name.split()[0]
    return {"Tetrahedron": (3,), "Hexahedron": (4,), "Prism": (3, 4), "Pyramid": (3, 4)}[family]


def _face_use(cell_faces: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """For each row of ``faces`` (sorted node tags), how many rows of ``cell_faces`` equal it."""
    both = np.concatenate([cell_faces, faces])
    _, inverse = np.unique(both, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)  # numpy 2.0.0 returned it with an extra axis
    uses = np.bincount(inverse[: len(cell_faces)], minlength=inverse.max() + 1 if len(inverse) else 0)
    return uses[inverse[len(cell_faces):]]


def _integrate(dim: int, name: str) -> tuple[float, np.ndarray]:
    tag = _physical_groups().get((dim, name))
    if tag is None:
        present = ", ".join(sorted(n for d, n in _physical_groups() if d == dim)) or "none"
        raise MeshError(f"no physical group '{name}' of dimension {dim} (present: {present})")
    measure, first = 0.0, np.zeros(3)
    for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
        for etype in gmsh.model.mesh.getElementTypes(dim, int(entity)):
            order = gmsh.model.mesh.getElementProperties(etype)[2]
            # det J of an order-p map has degree <= 3p: Gauss(3p) integrates it exactly on
            # straight-sided cells, to quadrature accuracy on curved ones.
            local, weights = gmsh.model.mesh.getIntegrationPoints(etype, f"Gauss{3 * order}")
            _, det, coord = gmsh.model.mesh.getJacobians(etype, local, int(entity))
            wdet = (np.asarray(det).reshape(-1, len(weights)) * np.asarray(weights)).reshape(-1)
            measure += float(wdet.sum())
            first += wdet @ np.asarray(coord).reshape(-1, 3)
    return measure, first


def _dims_present() -> str:
    dims = sorted({gmsh.model.mesh.getElementProperties(t)[1] for t in gmsh.model.mesh.getElementTypes()})
    return ", ".join(str(d) for d in dims) or "none"
