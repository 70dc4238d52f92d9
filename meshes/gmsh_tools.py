"""Small gmsh utilities every builder uses: named physical groups, sizes,
local refinement at interface patches, generation at a given order.

All functions act on the current gmsh model (``gmsh.model``) inside a
:func:`meshes.session.gmsh_session`.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import gmsh

from meshes.errors import MeshError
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


def generate(options: MeshOptions) -> None:
    """Generate the 3D mesh and raise it to the requested geometry order."""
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
