"""Small bodies for the mode-set tests: a steel bar of rectangular section (no double modes).

Bar [0, w] x [0, h] x [0, L] (m), long axis z, Q2 hexahedra (27 nodes, curved-capable
geometry order 2 on a straight box), E = 210 GPa, ν = 0.3, ρ = 7850 kg/m³ (library steel).
Interfaces end0 (z = 0) and end1 (z = L) with their centroids as reference points.
"""
from __future__ import annotations

from dataclasses import dataclass

from mpi4py import MPI

from meshes import registry
from meshes.options import MeshOptions
from reference.body_mesh import from_gmsh_model
from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
from reference.interfaces import interface


@dataclass
class Bar:
    eb: object
    K: object
    M: object
    interfaces: dict
    length: float
    width: float
    height: float

    @property
    def coords(self):
        return self.eb.owned_node_coordinates()


def bar(size=0.02, length=0.6, width=0.04, height=0.06, degree=2, comm=MPI.COMM_WORLD) -> Bar:
    body = from_gmsh_model(comm, lambda g: registry.build("bar", MeshOptions(size=size, hex=True, order=2),
                                                          {"length": length, "width": width, "height": height}),
                           source="bar")
    eb = elastic_body(body, degree=degree)
    ifs = {n: interface(eb, n) for n in ("end0", "end1")}
    return Bar(eb, assemble_stiffness(eb), assemble_mass(eb), ifs, length, width, height)
