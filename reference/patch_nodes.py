"""The mesh nodes of an interface patch, numbered globally, with their area weights.

A multibody code that attaches a joint to a patch node by node (Exudyn's
MarkerSuperElementRigid) needs the patch's node numbers into the node list
of the modal data file and a weight per node. The weight of node k is
w_k = ∫_patch N_k dA / A (the patch mean of the discrete field is Σ w_k u_k,
exactly the translation part of Bᵀu; Σ w_k = 1). For quadratic triangles the
vertex weights are 0 (∫N_vertex dA = 0), which is correct, not a defect.
"""
from __future__ import annotations

import dolfinx
import numpy as np

from reference.elasticity import ElasticBody
from reference.interfaces import PatchForms


def patch_nodes(eb: ElasticBody, surface: str) -> tuple[np.ndarray, np.ndarray]:
    """(global node indices (k,) int64, weights (k,)) of the patch nodes this rank owns.

    Node i of the displacement space owns DOFs 3i, 3i+1, 3i+2 (x, y, z) in the
    global (PETSc) numbering of the running partition. Weights are 1/m² · m² = 1.
    """
    body = eb.body
    body.surface_tag(surface)  # raises with the list of surfaces
    fdim = body.mesh.topology.dim - 1
    facets = body.facets(surface)
    nodes = dolfinx.fem.locate_dofs_topological(eb.V, fdim, facets)
    im = eb.V.dofmap.index_map
    owned = np.sort(np.asarray(nodes[nodes < im.size_local], dtype=np.int64))
    forms = PatchForms(eb, facets)          # the interface's own forms and rule (compiled once per run)
    area = forms.integral(1.0)
    vec = forms.load(forms.force, (1.0, 0.0, 0.0))
    weights = vec.getArray(readonly=True)[0::3][owned] / area
    vec.destroy()
    return owned + int(im.local_range[0]), np.array(weights)
