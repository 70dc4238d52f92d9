"""Linear elasticity on a body mesh: material fields, the stiffness and mass
forms, and their assembly into PETSc matrices.

Units: SI (Pa, kg/m^3, m). Displacements are vector Lagrange fields of
degree 1 or 2 (Q on hexahedra, P on tetrahedra).
"""
from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import numpy as np
import ufl

from core.errors import InputError
from reference import dolfinx_compat as dfx
from reference import quadrature
from reference.body_mesh import BodyMesh
from reference.materials import LIBRARY, Material, material
from reference.thin_body import warn_thin_body


def assign_materials(body: BodyMesh, override: str | Material | dict | None = None) -> dict[str, Material]:
    """Material of every physical volume.

    Volumes are named after library materials, which is the default. ``override``
    is one material for all volumes (library name or ``E=..,nu=..,rho=..``) or a
    dict {volume name: material}. Checked before any assembly.
    """
    if not body.volumes:
        raise InputError(f"{body.source or 'mesh'}: no physical volumes; every cell must belong to a named physical volume")
    result: dict[str, Material] = {}
    per_volume = override if isinstance(override, dict) else {}
    for unknown in set(per_volume) - set(body.volumes):
        raise InputError(
            f"material given for volume '{unknown}', which the mesh does not have (volumes: {', '.join(body.volumes)})"
        )
    for name in body.volumes:
        if name in per_volume:
            result[name] = material(per_volume[name])
        elif override is not None and not isinstance(override, dict):
            result[name] = material(override)
        elif name in LIBRARY:
            result[name] = LIBRARY[name]
        else:
            raise InputError(
                f"{body.source or 'mesh'}: volume '{name}' is not a library material name, so its material "
                f"must be given (e.g. --material E=210e9,nu=0.3,rho=7850 or --material {name}:steel)"
            )
    return result


@dataclass
class ElasticBody:
    """A body mesh with materials and a displacement space."""

    body: BodyMesh
    V: object
    materials: dict[str, Material]
    lam: object
    mu: object
    rho: object
    thin: object = None        # reference.thin_body.ThinBodyReport: the a-priori locking/flat-cell check

    @property
    def mesh(self):
        """The body's DOLFINx mesh."""
        return self.body.mesh

    @property
    def n_dofs(self) -> int:
        """Global number of displacement DOFs (nodes × 3, all ranks)."""
        im = self.V.dofmap.index_map
        return im.size_global * self.V.dofmap.index_map_bs


    def owned_node_coordinates(self) -> np.ndarray:
        """(n_owned_nodes, 3) coordinates of the displacement nodes this rank owns, in DOF order."""
        n_owned = self.V.dofmap.index_map.size_local
        return self.V.tabulate_dof_coordinates()[:n_owned]

    def function(self, name: str, values=None):
        """A displacement Function, optionally filled from a PETSc Vec (ghosts updated)."""
        u = dolfinx.fem.Function(self.V, name=name)
        if values is not None:
            n = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
            u.x.array[:n] = values.getArray(readonly=True)
            u.x.scatter_forward()
        return u


def elastic_body(body: BodyMesh, degree: int = 2, materials=None) -> ElasticBody:
    """The body with its displacement space (degree 1 or 2) and cellwise λ, μ (Pa) and ρ (kg/m³).

    materials: an override for :func:`assign_materials` (None: each volume's library material).
    """
    if degree not in (1, 2):
        raise InputError(f"element degree {degree!r}: must be 1 or 2 (--degree)")
    mats = assign_materials(body, materials)
    mesh = body.mesh
    V = dfx.vector_space(mesh, degree)
    Q = dfx.scalar_space(mesh, "DG", 0)
    lam, mu, rho = (dolfinx.fem.Function(Q, name=n) for n in ("lambda", "mu", "rho"))
    for name, tag in body.volumes.items():
        cells = body.cell_tags.find(tag)
        lam_v, mu_v = mats[name].lame
        dofs = dfx.cell_dofs(Q)[np.asarray(cells, dtype=np.int32), 0]
        lam.x.array[dofs] = lam_v
        mu.x.array[dofs] = mu_v
        rho.x.array[dofs] = mats[name].rho
    for f in (lam, mu, rho):
        f.x.scatter_forward()
    return ElasticBody(body, V, mats, lam, mu, rho, warn_thin_body(V, degree))


def epsilon(u):
    """Small strain ε(u) = sym(∇u) (UFL)."""
    return ufl.sym(ufl.grad(u))


def sigma(u, lam, mu):
    """Linear-elastic stress σ = 2μ ε(u) + λ tr(ε(u)) I (UFL; λ, μ in Pa)."""
    return 2.0 * mu * epsilon(u) + lam * ufl.tr(epsilon(u)) * ufl.Identity(len(u))


def stiffness_form(eb: ElasticBody, degree: int | None = None):
    """The compiled stiffness form ∫ σ(u) : ε(v) dx (quadrature: reference.quadrature, or ``degree``)."""
    u, v = ufl.TrialFunction(eb.V), ufl.TestFunction(eb.V)
    return dfx.form(ufl.inner(sigma(u, eb.lam, eb.mu), epsilon(v)) * quadrature.dx(eb, "stiffness", degree))


def mass_form(eb: ElasticBody, degree: int | None = None):
    """The compiled consistent-mass form ∫ ρ u·v dx (quadrature: reference.quadrature, or ``degree``)."""
    u, v = ufl.TrialFunction(eb.V), ufl.TestFunction(eb.V)
    return dfx.form(eb.rho * ufl.inner(u, v) * quadrature.dx(eb, "mass", degree))


def assemble_stiffness(eb: ElasticBody, bcs=()):
    """K with Dirichlet rows/columns replaced by the identity."""
    K = dfx.assemble_matrix(stiffness_form(eb), bcs, 1.0)
    K.setOption(K.Option.SYMMETRIC, True)
    return K


def assemble_mass(eb: ElasticBody, bcs=()):
    """Consistent mass M; Dirichlet rows/columns zeroed (diagonal 0: those modes go to infinity)."""
    M = dfx.assemble_matrix(mass_form(eb), bcs, 0.0)
    M.setOption(M.Option.SYMMETRIC, True)
    return M


def volume_and_mass(eb: ElasticBody) -> dict[str, tuple[float, float]]:
    """{volume name: (volume m^3, mass kg)} integrated over the mesh (exact for affine cells)."""
    dx = quadrature.dx(eb, "rigid_inertia", subdomain_data=eb.body.cell_tags)
    comm = eb.mesh.comm
    out = {}
    for name, tag in eb.body.volumes.items():
        vol = dolfinx.fem.assemble_scalar(dfx.form(1.0 * dx(tag)))
        mass = dolfinx.fem.assemble_scalar(dfx.form(eb.rho * dx(tag)))
        out[name] = (comm.allreduce(vol), comm.allreduce(mass))
    return out


def surface_areas(body: BodyMesh) -> dict[str, float]:
    """{surface name: area (m²)} of the body's physical surfaces."""
    ds = ufl.Measure("ds", domain=body.mesh, subdomain_data=body.facet_tags)
    comm = body.mesh.comm
    return {
        name: comm.allreduce(dolfinx.fem.assemble_scalar(dfx.form(1.0 * ds(tag))))
        for name, tag in body.surfaces.items()
    }
