"""Supports on interface patches.

A *Dirichlet support* fixes every displacement DOF on a tagged surface patch
(a clamp that makes the patch rigid and immovable). Constraints on the
patch's rigid-body fit Bᵀu (selected components at an interface's reference
point) are the alternative and live with the interface operator.
"""
from __future__ import annotations

import dolfinx
import numpy as np

from core.errors import InputError
from reference import dolfinx_compat as dfx
from reference.body_mesh import BodyMesh


def clamp_patches(V, body: BodyMesh, names) -> list:
    """Homogeneous Dirichlet conditions u = 0 on the named surfaces (validated first)."""
    names = list(names)
    for name in names:
        body.surface_tag(name)  # raises with the list of surfaces
    fdim = body.mesh.topology.dim - 1
    bcs = []
    for name in names:
        facets = body.facets(name)
        dofs = dolfinx.fem.locate_dofs_topological(V, fdim, facets)
        n_global = body.comm.allreduce(len(dofs))
        if n_global == 0:
            raise InputError(f"{body.source}: surface '{name}' has no DOFs to fix (is it empty?)")
        bcs.append(dolfinx.fem.dirichletbc(np.zeros(3, dtype=dfx.SCALAR), dofs, V))
    return bcs


def clamp_components(V, body: BodyMesh, surface: str, components=("ux", "uy", "uz")) -> list:
    """u_i = 0 for the given displacement components on every node of a surface."""
    fdim = body.mesh.topology.dim - 1
    facets = body.facets(surface)
    if tuple(components) == ("ux", "uy", "uz"):
        return clamp_patches(V, body, [surface])
    bcs = []
    for comp in components:
        i = ("ux", "uy", "uz").index(comp)
        Vi = V.sub(i)
        dofs = dolfinx.fem.locate_dofs_topological(Vi, fdim, facets)
        bcs.append(dolfinx.fem.dirichletbc(dfx.SCALAR(0.0), dofs, Vi))
    return bcs
