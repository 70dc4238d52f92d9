"""Supports on interface patches, and whether they hold the body.

Two kinds of support, chosen per support by the user:

* ``dirichlet``: the displacement components (ux, uy, uz; default all) of
  every node on the patch are fixed (:func:`clamp_patches`,
  :func:`clamp_components`). A clamp that also makes the patch rigid.
* ``interface`` (default): linear constraints on the patch's rigid-body fit
  Bᵀu — chosen components of (ux, uy, uz, rx, ry, rz) at the interface's
  reference point are zero ("x at point 1; x, y, z at point 7"). The patch
  itself stays free to deform, as a bushing or a spherical joint holds it.
  The columns C of B live with the interface operator (reference.interfaces);
  the exact constrained solve Cᵀu = 0 is reference.algebra.constrained.

Whether the supports leave a mechanism is decided before any assembly, from
the reference points alone (:func:`check_no_mechanism`): the rigid motions
(t, θ) give Bᵀu = (t + θ × p, θ) at an interface with reference point p, so
the stacked constrained rows must have rank 6.
"""
from __future__ import annotations

import dolfinx
import numpy as np

from core.errors import InputError
from reference import dolfinx_compat as dfx
from reference.body_mesh import BodyMesh
from reference.components import COMPONENTS, skew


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


def rigid_rows(point, components) -> np.ndarray:
    """Rows of the map (t, θ) -> Bᵀu for the given components at reference point ``point``."""
    G = np.zeros((6, 6))
    G[:3, :3] = np.eye(3)
    G[:3, 3:] = -skew(point)  # θ × p = −p × θ
    G[3:, 3:] = np.eye(3)
    return G[[COMPONENTS.index(c) if isinstance(c, str) else c for c in components]]


def check_no_mechanism(supports, points: dict[str, np.ndarray], source: str = "case") -> None:
    """Raise InputError naming the free rigid motion if the supports do not hold the body.

    points: interface name -> reference point (m). A Dirichlet support fixing all three
    displacements of a patch holds the body by itself.
    """
    rows = []
    for s in supports:
        if s.kind == "dirichlet":
            if len(s.components) == 3:
                return
            # A component-wise Dirichlet patch holds at least those translations and the
            # rotations they imply; treat it conservatively as its fit's translations.
            rows.append(rigid_rows(points[s.interface], s.components))
        else:
            rows.append(rigid_rows(points[s.interface], s.components))
    G = np.vstack(rows) if rows else np.zeros((0, 6))
    s_vals = np.linalg.svd(G, compute_uv=False) if G.size else np.zeros(0)
    scale = max(1.0, max((np.linalg.norm(p) for p in points.values()), default=1.0))
    rank = int(np.sum(s_vals > 1e-9 * scale))
    if rank < 6:
        _, _, vt = np.linalg.svd(G if G.size else np.zeros((1, 6)))
        free = vt[-1]
        t, th = free[:3], free[3:]
        what = (f"a rotation about axis {np.round(th / np.linalg.norm(th), 3).tolist()}"
                if np.linalg.norm(th) > 1e-6 else f"a translation along {np.round(t / np.linalg.norm(t), 3).tolist()}")
        raise InputError(
            f"{source}: the supports leave a mechanism ({6 - rank} free rigid-body motion(s), e.g. {what}); "
            "fix more components (e.g. add 'rz' at one interface) so the body is held statically determinate"
        )
