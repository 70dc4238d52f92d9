"""Helpers for the mesh tests: a gmsh session per test and small mesh queries."""
from __future__ import annotations

from types import SimpleNamespace

import gmsh
import numpy as np
import pytest

from meshes.session import gmsh_session


@pytest.fixture
def session():
    """A fresh gmsh session (model cleared) for the test body; finalised afterwards."""
    with gmsh_session(verbosity=0):
        yield gmsh


def cell_type_names() -> set[str]:
    """Names of the 3D element types present, e.g. {'Tetrahedron 10'}."""
    return {gmsh.model.mesh.getElementProperties(t)[0] for t in gmsh.model.mesh.getElementTypes(3)}


def n_cells() -> int:
    return sum(len(gmsh.model.mesh.getElementsByType(t)[0]) for t in gmsh.model.mesh.getElementTypes(3))


def edge_lengths() -> np.ndarray:
    """Lengths (m) of the distinct corner-to-corner edges of the 3D cells."""
    nodes, coords, _ = gmsh.model.mesh.getNodes()
    xyz = np.zeros((int(nodes.max()) + 1, 3))
    xyz[nodes] = coords.reshape(-1, 3)
    edges = []
    for t in gmsh.model.mesh.getElementTypes(3):
        edges.append(np.sort(gmsh.model.mesh.getElementEdgeNodes(t, -1, True).reshape(-1, 2), axis=1))
    edges = np.unique(np.concatenate(edges), axis=0)
    return np.linalg.norm(xyz[edges[:, 0]] - xyz[edges[:, 1]], axis=1)


@pytest.fixture
def q():
    """Mesh queries for tests: q.cell_type_names(), q.n_cells(), q.edge_lengths()."""
    return SimpleNamespace(cell_type_names=cell_type_names, n_cells=n_cells, edge_lengths=edge_lengths)
