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
from reference import quadrature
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


# The facets of one patch are marked with this value in a patch-only facet tag: the compiled forms then
# do not depend on the surface's tag, so one compilation serves every interface of every body of a run.
_PATCH = 1


class PatchForms:
    """The compiled interface forms of one body: ∫ (w₀ + w·r + r·(W r)) dA and the load forms a·v, (a × r)·v.

    r = x − c with the patch centroid c a Constant; the patch is chosen by the facet tag the forms are
    assembled with (:meth:`for_patch`). Quadrature: reference.quadrature's "interface" rule for all three.
    """

    def __init__(self, eb: ElasticBody, facets, degree: int | None = None):
        mesh = eb.mesh
        fdim = mesh.topology.dim - 1
        facets = np.asarray(facets, dtype=np.int32)
        tags = dolfinx.mesh.meshtags(mesh, fdim, facets, np.full(facets.size, _PATCH, dtype=np.int32))
        ds = quadrature.ds(eb, "interface", degree, subdomain_data=tags)(_PATCH)
        x = ufl.SpatialCoordinate(mesh)
        const = lambda shape: dolfinx.fem.Constant(mesh, np.zeros(shape, dtype=dfx.SCALAR))  # noqa: E731
        self.c, self.w0, self.w, self.W, self.a = const(3), const(()), const(3), const((3, 3)), const(3)
        r = x - self.c
        v = ufl.TestFunction(eb.V)
        self.moments = dfx.form((self.w0 + ufl.dot(self.w, r) + ufl.dot(r, ufl.dot(self.W, r))) * ds)
        self.force = dfx.form(ufl.inner(self.a, v) * ds)
        self.moment = dfx.form(ufl.inner(ufl.cross(self.a, r), v) * ds)
        self.comm = mesh.comm

    def integral(self, w0=0.0, w=np.zeros(3), W=np.zeros((3, 3))) -> float:
        """∫ (w₀ + w·r + r·(W r)) dA over the patch (all ranks)."""
        self.w0.value = w0
        self.w.value[:] = w
        self.W.value[:] = W
        return self.comm.allreduce(dolfinx.fem.assemble_scalar(self.moments))

    def load(self, form, a) -> PETSc.Vec:
        """The assembled load Vec of ``form`` (self.force or self.moment) for the constant vector ``a``."""
        self.a.value[:] = a
        return dfx.assemble_vector(form)


def interface(eb: ElasticBody, name: str, surface: str | None = None, point=None,
              degree: int | None = None) -> Interface:
    """Build the interface ``name`` on the physical surface ``surface`` (default: same name).

    degree: the quadrature degree of its forms (default: reference.quadrature's "interface" rule).
    """
    body = eb.body
    surface = surface or name
    body.surface_tag(surface)  # raises with the list of surfaces
    forms = PatchForms(eb, body.facets(surface), degree)
    area = forms.integral(1.0)
    if not area > 0.0:
        raise InputError(f"interface '{name}': surface '{surface}' has zero area (is it on the boundary?)")
    c = np.array([forms.integral(w=np.eye(3)[i]) for i in range(3)]) / area   # r = x while c = 0
    forms.c.value[:] = c
    J = np.empty((3, 3))
    for i in range(3):
        for j in range(i, 3):
            E = np.outer(np.eye(3)[i], np.eye(3)[j])
            # (r·r δ_ij − r_i r_j) = r·(W r) with W = δ_ij I − sym(e_i e_jᵀ)
            J[i, j] = J[j, i] = forms.integral(W=(np.eye(3) if i == j else 0.0) - 0.5 * (E + E.T))
    if np.linalg.cond(J) > 1e12:
        raise InputError(f"interface '{name}': surface '{surface}' is degenerate (a line?): its polar moment "
                         f"J is singular (eigenvalues {np.linalg.eigvalsh(J)})")
    Jinv = np.linalg.inv(J)
    at_c = [forms.load(forms.force, np.eye(3)[i] / area) for i in range(3)]
    at_c += [forms.load(forms.moment, Jinv @ np.eye(3)[i]) for i in range(3)]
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
