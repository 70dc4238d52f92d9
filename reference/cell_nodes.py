"""The corner nodes of every cell, numbered as the modal data file numbers its nodes.

A field viewer (ParaView through XDMF, a matplotlib render) needs the cells as lists of node
indices into ``/mesh/node_coordinates``. The displacement space's first DOFs of a cell are its
vertices (Lagrange DOFs are laid out vertices first, then edges, faces, interior), so the
corners of a degree-2 cell are its first 4 (tetrahedron) or 8 (hexahedron) nodes; their order is
changed from DOLFINx's (tensor-product order on hexahedra: 0 (0,0,0), 1 (1,0,0), 2 (0,1,0),
3 (1,1,0), ...) to VTK's/XDMF's (counter-clockwise faces: 0, 1, 3, 2, 4, 5, 7, 6). Mid-edge and
interior nodes are left out: a viewer draws straight-sided cells through the corners.
"""
from __future__ import annotations

import numpy as np

from reference import dolfinx_compat as dfx
from reference.elasticity import ElasticBody

#: DOLFINx vertex order -> VTK/XDMF vertex order, per cell type; and the XDMF topology name
VTK_ORDER = {"tetrahedron": (0, 1, 2, 3), "hexahedron": (0, 1, 3, 2, 4, 5, 7, 6)}
XDMF_TOPOLOGY = {"tetrahedron": "Tetrahedron", "hexahedron": "Hexahedron"}


def cell_corner_nodes(eb: ElasticBody) -> np.ndarray:
    """(owned cells, 4 or 8) int64: the corner nodes of the cells this rank owns, global node numbers, VTK order.

    Node i is DOFs 3i … 3i+2 of the global (PETSc) numbering of the running partition, the numbering of
    ``/mesh/node_coordinates``; cells in the rank's local order (gathered rank by rank they are the
    global cell order of the run, as ``/stress_modes/cell_centres``).
    """
    mesh = eb.mesh
    order = VTK_ORDER[dfx.cell_name(mesh)]
    n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
    local = dfx.cell_dofs(eb.V)[:n_cells][:, list(order)]
    im = eb.V.dofmap.index_map
    flat = im.local_to_global(np.ascontiguousarray(local.reshape(-1), dtype=np.int32))
    return np.asarray(flat, dtype=np.int64).reshape(local.shape)
