"""Interfaces (markers) on solid meshes: the operator B and its transpose.

Solid elements have no rotational DOFs, so an interface is a tagged surface
patch with a reference point. With r = x − c measured from the patch
centroid c, area A and J = ∫(r·r I − r rᵀ) dA (a 3×3 polar moment of area,
positive definite for any patch that is not a straight line):

* a unit force e_i at the interface is the traction e_i / A;
* a unit moment e_i is the traction (J⁻¹ e_i) × r;

the nodal loads of these six unit loads are the columns of B (N_dof × 6:
Fx, Fy, Fz, Mx, My, Mz). The transpose gives the least-squares rigid motion
of the patch, exactly for the discrete field:

    Bᵀu = [ (1/A) ∫ u dA ;  J⁻¹ ∫ r × u dA ]   (translation at c, rotation)

When the reference point p is not the centroid, loads and motions are moved
to p by the rigid transfer: a force F at p is F at c plus the moment
(p − c) × F, and the translation at p is u_c + θ × (p − c).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import dolfinx
import numpy as np
import ufl
from petsc4py import PETSc

from core.errors import InputError
from reference import dolfinx_compat as dfx
from reference.components import skew
from reference.elasticity import ElasticBody


@dataclass
class Interface:
    """An interface patch with its load/motion operator.

    name:      interface name (a scene or case refers to it)
    surface:   the mesh's physical surface
    area:      patch area, m^2
    centroid:  patch centroid c, m
    point:     reference point p, m (the centroid unless given)
    J:         ∫(r·r I − r rᵀ) dA about c, m^4
    columns:   6 PETSc Vecs: nodal loads of unit Fx, Fy, Fz, Mx, My, Mz at p
    """

    name: str
    surface: str
    area: float
    centroid: np.ndarray
    point: np.ndarray
    J: np.ndarray
    columns: list = field(repr=False)

    def motion(self, u: PETSc.Vec) -> np.ndarray:
        """Bᵀu: (ux, uy, uz) at the reference point and (rx, ry, rz), for a displacement Vec u."""
        return np.array([c.dot(u) for c in self.columns])

    def load_vector(self, load6) -> PETSc.Vec:
        """Nodal load of an interface load (Fx, Fy, Fz, Mx, My, Mz) at the reference point."""
        load6 = np.asarray(load6, dtype=float)
        f = self.columns[0].duplicate()
        f.zeroEntries()
        for c, s in zip(self.columns, load6):
            if s != 0.0:
                f.axpy(float(s), c)
        return f

    def matrix(self, components=range(6)) -> np.ndarray:
        """B restricted to the given columns as a dense (n_local, k) array (this rank's rows)."""
        return np.column_stack([self.columns[i].getArray(readonly=True) for i in components])


def _scalar(comm, form) -> float:
    return comm.allreduce(dolfinx.fem.assemble_scalar(dfx.form(form)))


def interface(eb: ElasticBody, name: str, surface: str | None = None, point=None) -> Interface:
    """Build the interface ``name`` on the physical surface ``surface`` (default: same name)."""
    body = eb.body
    surface = surface or name
    tag = body.surface_tag(surface)  # raises with the list of surfaces
    mesh, comm = eb.mesh, eb.mesh.comm
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=body.facet_tags)(tag)
    x = ufl.SpatialCoordinate(mesh)
    area = _scalar(comm, 1.0 * ds)
    if not area > 0.0:
        raise InputError(f"interface '{name}': surface '{surface}' has zero area (is it on the boundary?)")
    c = np.array([_scalar(comm, x[i] * ds) for i in range(3)]) / area
    cc = dolfinx.fem.Constant(mesh, np.asarray(c, dtype=dfx.SCALAR))
    r = x - cc
    J = np.empty((3, 3))
    for i in range(3):
        for j in range(i, 3):
            J[i, j] = J[j, i] = _scalar(comm, ((ufl.dot(r, r) if i == j else 0.0) - r[i] * r[j]) * ds)
    if np.linalg.cond(J) > 1e12:
        raise InputError(f"interface '{name}': surface '{surface}' is degenerate (a line?): its polar moment "
                         f"J is singular (eigenvalues {np.linalg.eigvalsh(J)})")
    Jinv = np.linalg.inv(J)
    v = ufl.TestFunction(eb.V)
    a = dolfinx.fem.Constant(mesh, np.zeros(3, dtype=dfx.SCALAR))
    force_form = dfx.form(ufl.inner(a, v) * ds)
    moment_form = dfx.form(ufl.inner(ufl.cross(a, r), v) * ds)
    at_c = []
    for i in range(3):
        a.value[:] = np.eye(3)[i] / area
        at_c.append(dfx.assemble_vector(force_form))
    for i in range(3):
        a.value[:] = Jinv @ np.eye(3)[i]
        at_c.append(dfx.assemble_vector(moment_form))
    p = c if point is None else np.asarray(point, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InputError(f"interface '{name}': reference point {point!r} must be three finite coordinates in m")
    # Loads at p -> loads at c: [F; M_c] = T [F; M_p] with M_c = M_p + (p − c) × F.
    T = np.eye(6)
    T[3:, :3] = skew(p - c)
    columns = []
    for k in range(6):
        col = at_c[0].duplicate()
        col.zeroEntries()
        for j in range(6):
            if T[j, k] != 0.0:
                col.axpy(T[j, k], at_c[j])
        columns.append(col)
    return Interface(name, surface, area, c, p, J, columns)
