"""The St. Venant–Kirchhoff internal force as a polynomial in u: its quadratic term.

With H = ∇u, ε(u) = sym H and the linear stress S_lin(A) = λ tr(A) I + 2μ A
(Pa), the SVK internal virtual work of reference.hyperelastic,
G(u; v) = ∫ S(E(u)) : δE(u)[v] dx with E = ε + ½HᵀH and δE[v] = ε(v) + sym(Hᵀ∇v),
is a cubic polynomial in u:

    f_int(u) = K u + B(u, u) + C(u, u, u)        (N)

    K u      : ∫ S_lin(ε(u)) : ε(v)
    B(u, u)  : ∫ ½ S_lin(HᵀH) : ε(v) + S_lin(ε(u)) : (Hᵀ∇v)
    C(u,u,u) : ∫ ½ S_lin(HᵀH) : (Hᵀ∇v)

This module gives the symmetric bilinear form B(a, b) (the polarisation of the
quadratic term, B(a, b) = B(b, a), B(u, u) the term above):

    B(a, b; v) = ∫ ½ S_lin(sym(∇aᵀ∇b)) : ε(v)
                   + ½ [S_lin(ε(a)) : (∇bᵀ∇v) + S_lin(ε(b)) : (∇aᵀ∇v)] dx

so that the derivative of the tangent stiffness at u = 0 in direction b,
applied to a, is (∂K_T/∂u [b]) a = 2 B(a, b) — the right-hand side of static
modal derivatives. Quadrature: the same rule as the SVK forms (degree 2p),
so B agrees with polarised differences of SVKOperator.internal_force to round-off.
"""
from __future__ import annotations

import dolfinx
import ufl
from petsc4py import PETSc

from reference import dolfinx_compat as dfx
from reference.elasticity import ElasticBody
from reference.hyperelastic import _dx


def linear_stress(A, lam, mu):
    """S_lin(A) = λ tr(A) I + 2μ A (Pa per unit A, 3×3) for a symmetric A."""
    return lam * ufl.tr(A) * ufl.Identity(3) + 2.0 * mu * A


def svk_quadratic_form(eb: ElasticBody, a, b, v=None, quadrature_degree: int | None = None):
    """B(a, b; v) (J per unit v) as a UFL linear form in v (default: a TestFunction); a, b Functions."""
    v = ufl.TestFunction(eb.V) if v is None else v
    lam, mu = eb.lam, eb.mu
    Ga, Gb, Gv = ufl.grad(a), ufl.grad(b), ufl.grad(v)
    Pab = ufl.sym(Ga.T * Gb)
    integrand = (0.5 * ufl.inner(linear_stress(Pab, lam, mu), ufl.sym(Gv))
                 + 0.5 * ufl.inner(linear_stress(ufl.sym(Ga), lam, mu), Gb.T * Gv)
                 + 0.5 * ufl.inner(linear_stress(ufl.sym(Gb), lam, mu), Ga.T * Gv))
    return integrand * _dx(eb, quadrature_degree)


class QuadraticForce:
    """Compiled B(a, b): ``force(a, b)`` is the assembled vector (N per unit a·b), a, b Vecs of eb.V.

    No Dirichlet conditions are applied (shapes that vanish on supported DOFs give a
    vector whose projection on such shapes is unaffected).
    """

    def __init__(self, eb: ElasticBody, quadrature_degree: int | None = None, jit_options: dict | None = None):
        self.eb = eb
        self.a = dolfinx.fem.Function(eb.V, name="a")
        self.b = dolfinx.fem.Function(eb.V, name="b")
        self._form = dfx.form(svk_quadratic_form(eb, self.a, self.b, quadrature_degree=quadrature_degree),
                              jit_options)
        self._n_owned = eb.V.dofmap.index_map.size_local * eb.V.dofmap.index_map_bs
        self.n_assemblies = 0

    def _set(self, f, vec: PETSc.Vec) -> None:
        f.x.array[: self._n_owned] = vec.getArray(readonly=True)
        f.x.scatter_forward()

    def __call__(self, a: PETSc.Vec, b: PETSc.Vec) -> PETSc.Vec:
        """B(a, b) as a new Vec (collective)."""
        self._set(self.a, a)
        self._set(self.b, b)
        self.n_assemblies += 1
        return dfx.assemble_vector(self._form)
