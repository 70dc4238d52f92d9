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
    curves:   physical curve name -> its line elements as node coordinates (k, p, 3), p = 2 or 3 nodes
              (end nodes first, gmsh's order), m: edges for supports, read on rank 0 and given to all ranks
    points:   physical point name -> node coordinates (k, 3), m
    group_nodes: physical surface, curve or point name -> the coordinates (k, 3) of its mesh nodes (m),
              for telling whether supports hold the body before any assembly
    """

    mesh: object
    cell_tags: object
    facet_tags: object
    volumes: dict[str, int]
    surfaces: dict[str, int]
    source: str = ""
    report: object = None  # meshes.checks.MeshReport from rank 0
    meta: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    points: dict = field(default_factory=dict)
    group_nodes: dict = field(default_factory=dict)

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


def _lower_groups(gmsh) -> tuple[dict, dict, dict]:
    """(curves, points, group_nodes) of the physical groups of dimension 0, 1 and 2 (see BodyMesh)."""
    curves, points, nodes = {}, {}, {}
    where = None                                   # node tag -> row of all_xyz, built for the first curve
    for dim, tag in gmsh.model.getPhysicalGroups():
        if dim > 2:
            continue
        name = gmsh.model.getPhysicalName(dim, tag) or f"{('point', 'curve', 'surface')[dim]}_{tag}"
        _, xyz = gmsh.model.mesh.getNodesForPhysicalGroup(dim, tag)
        xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
        nodes[name] = xyz
        if dim == 0:
            points[name] = xyz
        elif dim == 1:
            if where is None:
                all_tags, all_xyz, _ = gmsh.model.mesh.getNodes()
                all_xyz = np.asarray(all_xyz, dtype=float).reshape(-1, 3)
                where = np.full(int(np.max(all_tags)) + 1, -1, dtype=np.int64)
                where[np.asarray(all_tags, dtype=np.int64)] = np.arange(len(all_tags))
            segs = []
            for ent in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
                for etype, _, enodes in zip(*gmsh.model.mesh.getElements(dim, int(ent))):
                    k = gmsh.model.mesh.getElementProperties(etype)[3]
                    segs.append(all_xyz[where[np.asarray(enodes, dtype=np.int64)]].reshape(-1, k, 3))
            curves[name] = np.concatenate(segs) if segs else np.zeros((0, 2, 3))
    return curves, points, nodes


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
            return _physical_names(gmsh) + (report,) + _lower_groups(gmsh)

        volumes, surfaces, report, curves, points, group_nodes = run_on_root(comm, root_work,
                                                                             error_type=MeshError)  # every rank raises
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
    return BodyMesh(mesh, cell_tags, facet_tags, volumes, surfaces, source=source, report=report, curves=curves,
                    points=points, group_nodes=group_nodes)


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
        dims = sorted({int(d) for d, _ in gmsh.model.getEntities() if len(gmsh.model.mesh.getElementTypes(d))})
        if 3 not in dims:
            raise MeshError(f"mesh file '{path}' holds only {max(dims, default=0)}D elements (a surface or line "
                            "mesh): a body is meshed with solid (3D) elements; mesh the solid, e.g. `nomo mesh "
                            "import PART.step --size H -o PART.msh`, or gmsh's 3D mesh (gmsh -3)")

    return from_gmsh_model(comm, build, source=path, required_surfaces=required_surfaces, check=check)


class _null:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False
