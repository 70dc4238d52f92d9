"""A body mesh in DOLFINx: the mesh, its tags and the names of its physical groups.

gmsh runs on rank 0 only; an error found there (missing file, failed mesh
check) is broadcast and raised on every rank, so no rank is left waiting in
a collective.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from core.errors import MeshError
from core.parallel import run_on_root
from reference import dolfinx_compat as dfx


@dataclass
class BodyMesh:
    """A DOLFINx mesh with named physical groups.

    volumes:  physical volume name -> cell tag value (names are material names)
    surfaces: physical surface name -> facet tag value (interface patches)
    """

    mesh: object
    cell_tags: object
    facet_tags: object
    volumes: dict[str, int]
    surfaces: dict[str, int]
    source: str = ""
    report: object = None  # meshes.checks.MeshReport from rank 0
    meta: dict = field(default_factory=dict)

    @property
    def comm(self):
        """The MPI communicator the mesh is distributed over."""
        return self.mesh.comm

    def surface_tag(self, name: str) -> int:
        """The facet tag of the named physical surface; MeshError naming the surfaces there are otherwise."""
        try:
            return self.surfaces[name]
        except KeyError:
            raise MeshError(
                f"{self.source or 'mesh'}: no surface named '{name}' (surfaces: {', '.join(sorted(self.surfaces)) or 'none'})"
            ) from None

    def facets(self, name: str) -> np.ndarray:
        """Local facet indices of a named surface."""
        return self.facet_tags.find(self.surface_tag(name))


def _physical_names(gmsh) -> tuple[dict[str, int], dict[str, int]]:
    volumes, surfaces = {}, {}
    for dim, tag in gmsh.model.getPhysicalGroups():
        name = gmsh.model.getPhysicalName(dim, tag) or f"{'volume' if dim == 3 else 'surface'}_{tag}"
        if dim == 3:
            volumes[name] = tag
        elif dim == 2:
            surfaces[name] = tag
    return volumes, surfaces


def from_gmsh_model(comm, build, source: str = "", required_surfaces=(), check: bool = True) -> BodyMesh:
    """Build or open a gmsh model on rank 0 with ``build(gmsh)`` and distribute it.

    ``build`` runs inside a gmsh session on rank 0 only and must leave the
    model with a generated 3D mesh.
    """
    from meshes.session import gmsh_session

    with gmsh_session() if comm.rank == 0 else _null():
        def root_work():
            import gmsh

            build(gmsh)
            report = None
            if check:
                from meshes.checks import check_model

                report = check_model(required_surfaces=tuple(required_surfaces))
            return _physical_names(gmsh) + (report,)

        volumes, surfaces, report = run_on_root(comm, root_work, error_type=MeshError)  # every rank raises
        from meshes.checks import quality_warning

        poor = quality_warning(report, source or "mesh")
        if poor and comm.rank == 0:           # before any solve on it (nomo info, modes, reference, reduce)
            import warnings

            warnings.warn(poor, stacklevel=2)
        import gmsh as _g

        mesh, cell_tags, facet_tags = dfx.model_to_mesh(_g.model if comm.rank == 0 else None, comm, 0, gdim=3)
    mesh.name = os.path.basename(source) or "body"
    tdim = mesh.topology.dim
    dfx.create_connectivity(mesh, tdim - 1, tdim)
    return BodyMesh(mesh, cell_tags, facet_tags, volumes, surfaces, source=source, report=report)


def read_msh(path: str, comm, required_surfaces=(), check: bool = True) -> BodyMesh:
    """Read a gmsh .msh file into DOLFINx on the ranks of ``comm`` (collective)."""
    path = os.fspath(path)

    def build(gmsh):
        if not os.path.isfile(path):
            raise MeshError(f"mesh file '{path}' does not exist (write one with `nomo mesh NAME -o {path}`)")
        try:
            gmsh.open(path)
        except Exception as exc:  # gmsh raises a bare Exception
            raise MeshError(f"mesh file '{path}' could not be read by gmsh: {exc}") from None
        if not gmsh.model.mesh.getNodes()[0].size:
            raise MeshError(f"mesh file '{path}' holds no mesh nodes (is it a geometry-only file?)")

    return from_gmsh_model(comm, build, source=path, required_surfaces=required_surfaces, check=check)


class _null:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False
