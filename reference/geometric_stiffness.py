"""The geometric (initial-stress) stiffness K_geo(σ₀) of a body in a stress state σ₀.

Derivation. With the Green–Lagrange strain E(u) = ½(∇u + ∇uᵀ + ∇uᵀ∇u),
(∇u)_ij = ∂u_i/∂X_j, the internal virtual work of a stress S held at S = σ₀
is ∫ σ₀ : δE dx, and its variation in the direction Δu is the bilinear term

    δ²E(δu, Δu) = ½ (∇δuᵀ ∇Δu + ∇Δuᵀ ∇δu)

so, σ₀ being symmetric, the geometric stiffness form is

    a_geo(u, v) = ∫ σ₀ : (∇uᵀ ∇v) dx = ∫ σ₀_jk (∂u_i/∂X_j)(∂v_i/∂X_k) dx
                = ∫ (∇u σ₀) : ∇v dx                       (UFL: inner(grad(u) * σ₀, grad(v)))

symmetric in u and v, and linear in σ₀. It is model B of the paper (eq. 20):
K + K_geo(σ₀) is the stiffness of the body linearised about a prestressed
reference configuration; tension stiffens, compression softens.

The stress σ₀ = σ(u₀) = 2μ ε(u₀) + λ tr ε(u₀) I of a linear static
displacement u₀ enters as a UFL expression of a Function (no projection):
the form is evaluated at the quadrature points with the exact field
gradient. Quadrature degree (reference.quadrature, kind
"geometric_stiffness"): 3p on hexahedra and 3(p − 1) on simplices for
displacement degree p, which integrates σ₀ ∂u ∂v exactly on affine cells
(per reference direction σ₀, ∂u, ∂v of a Q_p field have degree ≤ p each; on
simplices each has total degree p − 1); on curved cells it is the same rule,
not exact.

Dirichlet DOFs: rows and columns are zeroed with diagonal 0, so that
K + s·K_geo keeps K's unit diagonal there and the Dirichlet DOFs take no part
in the eigenproblem K_geo φ = μ K φ (they give μ = 0).

Units: σ₀ in Pa, K_geo in N/m (as K).
"""
from __future__ import annotations

import dolfinx
import ufl
from petsc4py import PETSc

from core.errors import InputError
from reference import dolfinx_compat as dfx
from reference import quadrature
from reference.elasticity import ElasticBody, sigma


def geometric_stiffness_form(eb: ElasticBody, sigma0, degree: int | None = None):
    """The compiled form a_geo(u, v) = ∫ (∇u σ₀) : ∇v dx for a 3×3 UFL stress expression σ₀ (Pa)."""
    shape = getattr(sigma0, "ufl_shape", None)
    if shape != (3, 3):
        raise InputError(f"geometric stiffness: σ₀ must be a 3×3 UFL tensor expression, got shape {shape!r}")
    u, v = ufl.TrialFunction(eb.V), ufl.TestFunction(eb.V)
    return dfx.form(ufl.inner(ufl.grad(u) * sigma0, ufl.grad(v)) * quadrature.dx(eb, "geometric_stiffness", degree))


class GeometricStiffness:
    """K_geo(σ(u₀)) for many displacement states u₀ with one compiled form.

    ``assemble(u0)`` takes a displacement PETSc Vec (the layout of eb.V,
    e.g. a linear static solution, m) and returns a new assembled K_geo
    (N/m, N_dof × N_dof, same sparsity as K). ``bcs``: Dirichlet conditions;
    their rows and columns are zero with diagonal 0.
    """

    def __init__(self, eb: ElasticBody, bcs=(), degree: int | None = None):
        self.eb = eb
        self.bcs = list(bcs)
        self.u0 = dolfinx.fem.Function(eb.V, name="u0")
        self.sigma0 = sigma(self.u0, eb.lam, eb.mu)
        self.form = geometric_stiffness_form(eb, self.sigma0, degree)

    def assemble(self, u0: PETSc.Vec, scale: float = 1.0) -> PETSc.Mat:
        """K_geo(σ(scale · u0)) (K_geo is linear in u0)."""
        n = self.eb.V.dofmap.index_map.size_local * self.eb.V.dofmap.index_map_bs
        self.u0.x.array[:n] = scale * u0.getArray(readonly=True)
        self.u0.x.scatter_forward()
        Kg = dfx.assemble_matrix(self.form, self.bcs, 0.0)
        Kg.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        return Kg


def assemble_geometric_stiffness(eb: ElasticBody, u0: PETSc.Vec, bcs=(), scale: float = 1.0) -> PETSc.Mat:
    """K_geo of the linear-elastic stress of displacement ``u0`` (one-off; see GeometricStiffness)."""
    return GeometricStiffness(eb, bcs).assemble(u0, scale)


def stiffened(K: PETSc.Mat, Kg: PETSc.Mat, scale: float = 1.0) -> PETSc.Mat:
    """K + scale·K_geo as a new matrix (K's Dirichlet unit diagonal kept: K_geo is 0 there)."""
    A = K.duplicate(copy=True)
    # Same form space and Dirichlet set -> K_geo's pattern is K's (a subset is all PETSc needs).
    A.axpy(float(scale), Kg, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    return A
