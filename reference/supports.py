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

* ``dirichlet`` on a physical surface, curve (edges) or point of the mesh
  by name, without an interface (:func:`clamp_group`): chosen displacement
  components of every node there are fixed — a simply supported edge is
  ``uy`` on a curve, a roller a component at a point. The nodes of a curve
  are the displacement DOFs on its line elements (end and mid nodes, and the
  segments between them), of a point those at its position; both are found
  from the DOF coordinates, so they hold for any element degree.

Whether the supports leave a mechanism is decided before any assembly, from
the reference points and the group nodes alone (:func:`check_no_mechanism`):
the rigid motions (t, θ) give Bᵀu = (t + θ × p, θ) at an interface with
reference point p and u = t + θ × x at a node x, so the stacked constrained
rows must have rank 6.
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


GROUP_KINDS = ("surface", "curve", "point")


def group_nodes_local(V, body: BodyMesh, on: str, name: str) -> np.ndarray:
    """Local node (block) indices of V on the physical curve or point ``name`` (owned and ghost nodes)."""
    X = V.tabulate_dof_coordinates()[:, :3]
    lo, hi = X.min(axis=0) if len(X) else np.zeros(3), X.max(axis=0) if len(X) else np.zeros(3)
    scale = max(float(body.comm.allreduce(np.linalg.norm(hi - lo), op=_max_op())), 1e-300)
    tol = 1e-9 * scale                 # DOFs on a group sit on it up to round-off of their coordinates
    if on == "point":
        pts = body.points[name]
        d = np.min(np.linalg.norm(X[:, None, :] - pts[None, :, :], axis=2), axis=1) if len(pts) else np.full(len(X), np.inf)
        return np.flatnonzero(d <= tol)
    segs = body.curves[name]
    if segs.shape[1] == 3:             # gmsh's 3-node line: end, end, middle -> the two halves
        segs = np.concatenate([segs[:, [0, 2]], segs[:, [2, 1]]])
    a, b = segs[:, 0], segs[:, 1]
    box_lo, box_hi = np.minimum(a, b).min(axis=0) - tol, np.maximum(a, b).max(axis=0) + tol
    cand = np.flatnonzero(np.all((X >= box_lo) & (X <= box_hi), axis=1))
    on_curve = np.zeros(len(cand), dtype=bool)
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    for start in range(0, len(cand), 4096):
        P = X[cand[start:start + 4096]]
        t = np.clip(np.einsum("pij,ij->pi", P[:, None, :] - a[None], ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
        d = np.linalg.norm(P[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2).min(axis=1)
        on_curve[start:start + 4096] = d <= tol
    return cand[on_curve]


def _max_op():
    from mpi4py import MPI

    return MPI.MAX


def clamp_group(V, body: BodyMesh, on: str, name: str, components=("ux", "uy", "uz")) -> list:
    """u_i = 0 for the given components on every node of a physical surface, curve or point (by name)."""
    if on == "surface":
        body.surface_tag(name)         # raises with the list of surfaces
        return clamp_components(V, body, name, components)
    groups = body.curves if on == "curve" else body.points
    if name not in groups:
        raise InputError(f"{body.source or 'mesh'}: no physical {on} named '{name}' (physical {on}s: "
                         f"{', '.join(sorted(groups)) or 'none'}; name them with `nomo mesh import ... "
                         f"--{on}-group {name}=IDS` or in gmsh)")
    nodes = group_nodes_local(V, body, on, name)
    if body.comm.allreduce(len(nodes)) == 0:
        raise InputError(f"{body.source}: physical {on} '{name}' has no displacement DOFs on it (is it on the "
                         "meshed solid?)")
    bs = V.dofmap.index_map_bs
    bcs = []
    for comp in components:
        i = ("ux", "uy", "uz").index(comp)
        dofs = (bs * nodes + i).astype(np.int32)
        bcs.append(dolfinx.fem.dirichletbc(dfx.SCALAR(0.0), dofs, V.sub(i)))
    return bcs


def rigid_rows(point, components) -> np.ndarray:
    """Rows of the map (t, θ) -> Bᵀu for the given components at reference point ``point``."""
    G = np.zeros((6, 6))
    G[:3, :3] = np.eye(3)
    G[:3, 3:] = -skew(point)  # θ × p = −p × θ
    G[3:, 3:] = np.eye(3)
    return G[[COMPONENTS.index(c) if isinstance(c, str) else c for c in components]]


def check_no_mechanism(supports, points: dict[str, np.ndarray], source: str = "case", group_nodes=None) -> None:
    """Raise InputError naming the free rigid motion if the supports do not hold the body.

    points: interface name -> reference point (m). A Dirichlet support fixing all three
    displacements of a patch holds the body by itself. group_nodes: physical group name -> its
    node coordinates (k, 3) (BodyMesh.group_nodes), for supports on surfaces, curves and points.
    """
    rows = []
    for s in supports:
        on = getattr(s, "on", "interface")
        if on != "interface":
            xyz = np.asarray((group_nodes or {})[s.interface], dtype=float)
            # the rows of every node; their Gram matrix has the same rank and stays 6 x 6
            R = np.vstack([rigid_rows(x, s.components) for x in xyz]) if len(xyz) else np.zeros((0, 6))
            if len(R):
                w, V_ = np.linalg.eigh(R.T @ R)
                rows.append((np.sqrt(np.clip(w, 0.0, None))[:, None] * V_.T))
            continue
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
