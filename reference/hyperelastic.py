"""St. Venant–Kirchhoff solid: linear material, Green–Lagrange strain.

Total Lagrangian, on the reference configuration of an :class:`ElasticBody`
(λ, μ DG0 fields in Pa, displacement u in m):

    F = I + ∇u,   E = ½(FᵀF − I),   S = λ tr(E) I + 2μ E   (2nd Piola–Kirchhoff, Pa)
    P = F S                                                  (1st Piola–Kirchhoff, Pa)
    W(u) = ∫ (λ/2 tr(E)² + μ E:E) dx                        (strain energy, J)
    G(u; v) = ∫ P : ∇v dx = δW(u)[v]                         (internal virtual work, J per unit v)
    K_T(u) = δG(u; v)[du]                                    (consistent tangent, ufl.derivative)

For small u, K_T(0) is the linear stiffness of :mod:`reference.elasticity`.

Quadrature: degree 2p for elements of degree p (3 × 3 × 3 Gauss points on
Q2 hexahedra, the usual full integration) unless given. It integrates
K_T(0) exactly on straight-sided cells; UFL's own estimate for the cubic
P(∇u) is degree 14 on Q2 (512 points per cell, ~19× the work) for no
accuracy that matters: residual and tangent use the same rule, so Newton
stays consistent.
The UFL builders (``svk_*``) are shared by every nonlinear analysis; the
:class:`SVKOperator` compiles them once and evaluates the internal force
vector, the tangent matrix and the energy for a displacement Vec, so a
static Newton loop and a transient integrator use the same objects.
"""
from __future__ import annotations

import dolfinx
import ufl
from petsc4py import PETSc

from reference import dolfinx_compat as dfx
from reference.elasticity import ElasticBody


# ---------------------------------------------------------------- UFL expressions
def deformation_gradient(u):
    """F = I + ∇u (dimensionless, 3×3)."""
    return ufl.Identity(len(u)) + ufl.grad(u)


def green_lagrange(u):
    """E = ½(FᵀF − I) (dimensionless, 3×3)."""
    F = deformation_gradient(u)
    return 0.5 * (F.T * F - ufl.Identity(len(u)))


def svk_second_piola(u, lam, mu):
    """S = λ tr(E) I + 2μ E (Pa, 3×3)."""
    E = green_lagrange(u)
    return lam * ufl.tr(E) * ufl.Identity(len(u)) + 2.0 * mu * E


def svk_first_piola(u, lam, mu):
    """P = F S (Pa, 3×3): force per reference area."""
    return deformation_gradient(u) * svk_second_piola(u, lam, mu)


def svk_energy_density(u, lam, mu):
    """ψ = λ/2 tr(E)² + μ E:E (J/m³)."""
    E = green_lagrange(u)
    return 0.5 * lam * ufl.tr(E) ** 2 + mu * ufl.inner(E, E)


def default_quadrature_degree(eb: ElasticBody) -> int:
    """2p for displacement elements of degree p."""
    return 2 * dfx.space_degree(eb.V)


def _dx(eb: ElasticBody, quadrature_degree: int | None):
    q = default_quadrature_degree(eb) if quadrature_degree is None else int(quadrature_degree)
    return ufl.dx(domain=eb.mesh, metadata={"quadrature_degree": q})


def svk_energy_form(eb: ElasticBody, u, quadrature_degree: int | None = None):
    """Strain energy W(u) = ∫ ψ dx (J) as a UFL scalar form."""
    return svk_energy_density(u, eb.lam, eb.mu) * _dx(eb, quadrature_degree)


def svk_residual_form(eb: ElasticBody, u, v=None, quadrature_degree: int | None = None):
    """Internal virtual work G(u; v) = ∫ P(u) : ∇v dx as a UFL linear form in v (default: a TestFunction)."""
    v = ufl.TestFunction(eb.V) if v is None else v
    return ufl.inner(svk_first_piola(u, eb.lam, eb.mu), ufl.grad(v)) * _dx(eb, quadrature_degree)


def svk_tangent_form(eb: ElasticBody, u, residual=None, du=None):
    """Consistent tangent K_T(u) = ∂G/∂u [du] as a UFL bilinear form (symmetric: G derives from W)."""
    residual = svk_residual_form(eb, u) if residual is None else residual
    du = ufl.TrialFunction(eb.V) if du is None else du
    return ufl.derivative(residual, u, du)


def green_lagrange_rate(u, v):
    """Ė = ½(Fᵀ∇v + ∇vᵀF) (1/s, 3×3): the Green–Lagrange strain rate of a velocity v at u.

    Zero for every rigid velocity of the current configuration (∇v = W F, W skew), at any
    rotation; the linear rate sym(∇v) is zero only for rigid velocities of the reference one.
    """
    F = deformation_gradient(u)
    return 0.5 * (F.T * ufl.grad(v) + ufl.grad(v).T * F)


def viscous_residual_form(eb: ElasticBody, u, v, w=None, quadrature_degree: int | None = None):
    """Objective stiffness-proportional (Kelvin–Voigt) damping ∫ F S_v : ∇w dx per unit β (N/s · s).

    S_v = λ tr(Ė) I + 2μ Ė with Ė the Green–Lagrange strain rate: the SVK law applied to the
    rate. At u = 0 the form is K v (the linear stiffness times v), so β times it is the damping
    β K v of the linear analysis; for any u it vanishes on rigid velocities, and its power
    w = v is ∫ Ė : C : Ė ≥ 0.
    """
    w = ufl.TestFunction(eb.V) if w is None else w
    Ed = green_lagrange_rate(u, v)
    Sv = eb.lam * ufl.tr(Ed) * ufl.Identity(len(u)) + 2.0 * eb.mu * Ed
    return ufl.inner(deformation_gradient(u) * Sv, ufl.grad(w)) * _dx(eb, quadrature_degree)


# ---------------------------------------------------------------- compiled operator
class SVKOperator:
    """Compiled SVK forms on a body: ``internal_force(u)``, ``tangent(u)``, ``energy(u)``.

    ``u`` arguments are PETSc Vecs in the layout of ``eb.V`` (owned entries;
    ghosts are refreshed here). Dirichlet ``bcs`` are applied to what is
    returned: internal-force entries at fixed DOFs are zero, tangent rows and
    columns of fixed DOFs are the identity. The operator keeps one Function
    ``self.u`` as the state the forms read; it is overwritten by each call.
    """

    def __init__(self, eb: ElasticBody, bcs=(), quadrature_degree: int | None = None, jit_options: dict | None = None):
        self.eb = eb
        self.bcs = list(bcs)
        self.u = dolfinx.fem.Function(eb.V, name="u")
        residual = svk_residual_form(eb, self.u, quadrature_degree=quadrature_degree)
        self._residual = dfx.form(residual, jit_options)
        self._tangent = dfx.form(svk_tangent_form(eb, self.u, residual), jit_options)
        self._energy = dfx.form(svk_energy_form(eb, self.u, quadrature_degree), jit_options)
        self._n_owned = eb.V.dofmap.index_map.size_local * eb.V.dofmap.index_map_bs

    def set_state(self, u: PETSc.Vec) -> None:
        """Copy u (owned values) into the state Function and update its ghosts."""
        self.u.x.array[: self._n_owned] = u.getArray(readonly=True)
        self.u.x.scatter_forward()

    def internal_force(self, u: PETSc.Vec, out: PETSc.Vec | None = None) -> PETSc.Vec:
        """f_int(u) = ∂W/∂u (N), entries at Dirichlet DOFs zero. Written into ``out`` when given."""
        self.set_state(u)
        f = dfx.assemble_vector(self._residual)
        dfx.set_bc(f, self.bcs)
        if out is None:
            return f
        f.copy(out)
        f.destroy()
        return out

    def tangent(self, u: PETSc.Vec) -> PETSc.Mat:
        """K_T(u) (N/m), symmetric, Dirichlet rows/columns replaced by the identity."""
        self.set_state(u)
        K = dfx.assemble_matrix(self._tangent, self.bcs, 1.0)
        K.setOption(K.Option.SYMMETRIC, True)
        return K

    def energy(self, u: PETSc.Vec) -> float:
        """Strain energy W(u) (J), summed over ranks."""
        self.set_state(u)
        return self.eb.mesh.comm.allreduce(dolfinx.fem.assemble_scalar(self._energy))


class ViscousOperator:
    """Compiled objective damping forms (per unit β): ``force(u, v)`` and ``tangent(u)`` = ∂force/∂v.

    force(u, v) = ∫ F(u) S_v(u, v) : ∇w dx (N per unit β in s), :func:`viscous_residual_form`;
    tangent(u) is its (linear) derivative in v, symmetric, = K at u = 0. The force has all rows
    (as K v: the damping power of driven DOFs counts); Dirichlet ``bcs`` make the tangent's rows
    and columns the identity.
    """

    def __init__(self, eb: ElasticBody, bcs=(), quadrature_degree: int | None = None, jit_options: dict | None = None):
        self.eb = eb
        self.bcs = list(bcs)
        self.u = dolfinx.fem.Function(eb.V, name="u")
        self.v = dolfinx.fem.Function(eb.V, name="v")
        residual = viscous_residual_form(eb, self.u, self.v, quadrature_degree=quadrature_degree)
        self._force = dfx.form(residual, jit_options)
        self._tangent = dfx.form(ufl.derivative(residual, self.v, ufl.TrialFunction(eb.V)), jit_options)
        self._n_owned = eb.V.dofmap.index_map.size_local * eb.V.dofmap.index_map_bs

    def _set(self, f, x: PETSc.Vec) -> None:
        f.x.array[: self._n_owned] = x.getArray(readonly=True)
        f.x.scatter_forward()

    def force(self, u: PETSc.Vec, v: PETSc.Vec, out: PETSc.Vec | None = None) -> PETSc.Vec:
        """∫ F S_v : ∇w dx (N/s; times β in s: N), all rows; into ``out`` when given."""
        self._set(self.u, u)
        self._set(self.v, v)
        f = dfx.assemble_vector(self._force)
        if out is None:
            return f
        f.copy(out)
        f.destroy()
        return out

    def tangent(self, u: PETSc.Vec) -> PETSc.Mat:
        """∂force/∂v at u (N/m per unit β), symmetric; Dirichlet rows/columns the identity."""
        self._set(self.u, u)
        K = dfx.assemble_matrix(self._tangent, self.bcs, 1.0)
        K.setOption(K.Option.SYMMETRIC, True)
        return K
