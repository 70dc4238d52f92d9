"""Quadrature degrees of nomo's forms, from the polynomial degree of each integrand.

Left to itself UFL estimates a degree from the integrand's factors *and* the
geometry (inverse Jacobians, det J of a degree-2 coordinate map), which on
Q2 hexahedra with Q2 geometry came out at 10–11 for K and M: 216 points per
cell, where 27 integrate the form exactly on an affine cell. Too many points
make the first-run JIT and every assembly slower and buy no accuracy.

Each form kind below has the degree of its integrand on an **affine** cell
(a tetrahedron, or a parallelepiped hexahedron: the map from the reference
cell is x = x₀ + A ξ), for displacement degree p, and the degree of the rule
it is given:

=======================  ========================  ======================  ======================
kind                     integrand                 hexahedron: integrand,  tetrahedron: integrand,
                                                   rule                    rule
=======================  ========================  ======================  ======================
``mass``                 ρ u·v                     2p, 2p                  2p, 2p
``stiffness``            σ(u) : ε(v)               2p, 2p                  2(p − 1), 2(p − 1)
``geometric_stiffness``  (∇u σ(u₀)) : ∇v           3p, 3p                  3(p − 1), 3(p − 1)
``stress``               σ(u) : τ (τ cellwise 0)   p, p                    p − 1, p − 1
``body_load``            ρ (a₀ + A x)·v            p + 1, 2p               p + 1, 2p
``rigid_inertia``        ρ, ρ x, ρ x xᵀ            2, 2p                   2, 2p
``interface``            (facets) 1, x, r rᵀ,      p + 1 (≥ 2), same       p + 1 (≥ 2), same
                         a·v, (a × r)·v
=======================  ========================  ======================  ======================

ρ, λ, μ are piecewise constant (DG0). On a hexahedron the degree is per
reference direction (Q_p fields): FFCx's default rule there is the tensor
Gauss–Jacobi rule with ⌊d/2⌋ + 1 points per direction, exact to degree
2⌊d/2⌋ + 1 in each direction. On a tetrahedron it is the total degree.

``body_load`` and ``rigid_inertia`` take the rule of M (2p ≥ their degree,
and a few vector or scalar integrals cost nothing): a functional ∫ρ w·v of a
field w in the FE space is then wᵀM v to round-off on every cell, curved
ones included — the rigid-body mass, first moment and inertia of
reduction/invariants.py agree with those of M (x is in the space when the
geometry degree is at most p), and an inertia load of a rigid acceleration
is M times the rigid field, so inertia relief takes it out exactly
(reference/unit_geometric_stiffness.py). All interface forms share one rule,
so that Bᵀ of a rigid motion is the motion exactly (reference/interfaces.py:
J, the area and the load columns are integrals of the same rule).

On curved cells (geometry degree g = 2) the integrands are no longer
polynomials (the inverse Jacobian is rational) and no rule is exact. On
tetrahedra every rule is then raised by 2(g − 1): the Jacobian has degree
g − 1 there (0 on an affine cell), and K of P2 tetrahedra comes to degree 4,
the rule of the St. Venant–Kirchhoff forms (2p, below), so that the linear
stiffness and the SVK tangent at u = 0 are the same matrix on curved cells
as on affine ones — models A, B and C then differ by their mechanics, not by
their quadrature (with K at degree 2 the anti-roll bar's small-load
nonlinear response was 0.5 % off the linear one,
tests/reference/test_antiroll_bar_table2.py). On hexahedra the rules stay:
K and M at 2p already are the SVK rule.
``tests/reference/test_quadrature_degrees.py`` checks, per kind, that the
rule integrates the form exactly on affine cells (against a rule 4 degrees
higher) and, where the rule is the integrand's degree, that the next rule
with fewer points does not.

The geometrically nonlinear forms (reference/hyperelastic.py,
reference/svk_expansion.py, reference/quadrature_gradients.py) keep their
own documented rule (2p): their integrands have degree 4p, and the reduced
tensors must use the very rule of the assembled forms they are checked
against.
"""
from __future__ import annotations

import ufl

from core.errors import InputError
from reference import dolfinx_compat as dfx

_HEX = ("hexahedron", "quadrilateral")

# kind -> (integrand degree on an affine hexahedron per reference direction, on a simplex in total),
# p: the displacement degree
INTEGRAND_DEGREES = {
    "mass": (lambda p: 2 * p, lambda p: 2 * p),
    "stiffness": (lambda p: 2 * p, lambda p: 2 * (p - 1)),
    "geometric_stiffness": (lambda p: 3 * p, lambda p: 3 * (p - 1)),
    "stress": (lambda p: p, lambda p: p - 1),
    "body_load": (lambda p: p + 1, lambda p: p + 1),
    "rigid_inertia": (lambda p: 2, lambda p: 2),
    "interface": (lambda p: max(p + 1, 2), lambda p: max(p + 1, 2)),
}
KINDS = tuple(INTEGRAND_DEGREES)
# kinds integrated with the rule of another kind (that of M: see the module docstring)
RULE_OF = {"body_load": "mass", "rigid_inertia": "mass"}


def _check(kind: str) -> None:
    if kind not in INTEGRAND_DEGREES:
        raise InputError(f"quadrature degree: form kind {kind!r} is unknown (kinds: {', '.join(KINDS)})")


def integrand_degree(kind: str, cell: str, p: int) -> int:
    """The polynomial degree of form ``kind``'s integrand on an affine ``cell`` for displacement degree p."""
    _check(kind)
    hexa, simplex = INTEGRAND_DEGREES[kind]
    return max(int((hexa if cell in _HEX else simplex)(int(p))), 0)


def degree_for(kind: str, cell: str, p: int, geometry_degree: int = 1) -> int:
    """The quadrature degree of form ``kind`` on ``cell`` ('tetrahedron', 'hexahedron') for displacement degree p.

    geometry_degree: of the cells' coordinate map (2: curved cells; see the module docstring).
    """
    _check(kind)
    own = integrand_degree(kind, cell, p)
    rule = max(own, integrand_degree(RULE_OF[kind], cell, p)) if kind in RULE_OF else own
    if cell not in _HEX:
        rule += 2 * (int(geometry_degree) - 1)
    return rule


def quadrature_degree(eb, kind: str) -> int:
    """The degree of form ``kind`` for the body ``eb`` (a reference.elasticity.ElasticBody): its cells and p."""
    return degree_for(kind, dfx.cell_name(eb.mesh), dfx.space_degree(eb.V), dfx.geometry_degree(eb.mesh))


def dx(eb, kind: str, degree: int | None = None, **kwargs):
    """The cell measure of ``eb``'s mesh with the quadrature degree of ``kind`` (or ``degree``, a test's override)."""
    q = quadrature_degree(eb, kind) if degree is None else int(degree)
    return ufl.Measure("dx", domain=eb.mesh, metadata={"quadrature_degree": q}, **kwargs)


def ds(eb, kind: str = "interface", degree: int | None = None, **kwargs):
    """The exterior-facet measure of ``eb``'s mesh with the quadrature degree of ``kind`` (or ``degree``)."""
    q = quadrature_degree(eb, kind) if degree is None else int(degree)
    return ufl.Measure("ds", domain=eb.mesh, metadata={"quadrature_degree": q}, **kwargs)
