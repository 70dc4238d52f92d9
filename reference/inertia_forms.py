"""UFL forms of the rigid-body inertia of a body and of its floating-frame invariants.

Everything is an integral over the undeformed body with the density field
ρ (kg/m³) of :class:`reference.elasticity.ElasticBody`, x measured from the
mesh origin (the body frame), and skew(a) b = a × b, so that
skew(a)ᵀ skew(b) = (a·b) I − b aᵀ:

* mass                m = ∫ρ dV                                   (kg)
* first moment        S = ∫ρ x dV                                 (kg·m, 3)
* inertia tensor      I = ∫ρ (x·x I − x xᵀ) dV about the origin   (kg·m², 3×3)

and the linear functionals of a displacement field v that give the terms of
S(q) and I(q) linear in the modal coordinates (x → x + Φq):

* translational       t_i(v) = ∫ρ v_i dV                 (S's term:  C_t = ∫ρ Φ dV)
* rotational          r_i(v) = ∫ρ (skew(x)ᵀ v)_i dV = −∫ρ (x × v)_i dV
* inertia, 1st order  j_ab(v) = ∫ρ (2 x·v δ_ab − x_a v_b − v_a x_b) dV
                      (= ∫ρ (skew(x)ᵀ skew(v) + skew(v)ᵀ skew(x))_ab dV, symmetric: 6 pairs)

The integrals are exact for straight-sided cells at the quadrature degree
UFL estimates (polynomial integrands). reduction/invariants.py applies the
functionals (assembled as vectors) to mode sets.
"""
from __future__ import annotations

import dolfinx
import numpy as np
import ufl

from reference import dolfinx_compat as dfx
from reference.elasticity import ElasticBody

# The six independent (a, b) entries of a symmetric 3×3 tensor, in this order.
SYMMETRIC_PAIRS = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


def _scalar(eb: ElasticBody, integrand) -> float:
    comm = eb.mesh.comm
    return comm.allreduce(dolfinx.fem.assemble_scalar(dfx.form(integrand * ufl.dx(domain=eb.mesh))))


def rigid_inertia(eb: ElasticBody) -> tuple[float, np.ndarray, np.ndarray]:
    """(m in kg, S (3,) in kg·m, I (3, 3) in kg·m² about the origin), the same on every rank."""
    x = ufl.SpatialCoordinate(eb.mesh)
    rho = eb.rho
    m = _scalar(eb, rho)
    S = np.array([_scalar(eb, rho * x[i]) for i in range(3)])
    inertia = np.empty((3, 3))
    for a, b in SYMMETRIC_PAIRS:
        integrand = rho * ((ufl.dot(x, x) if a == b else 0.0) - x[a] * x[b])
        inertia[a, b] = inertia[b, a] = _scalar(eb, integrand)
    return m, S, inertia


def _vectors(eb: ElasticBody, integrands) -> list:
    return [dfx.assemble_vector(dfx.form(f * ufl.dx)) for f in integrands]


def translation_functionals(eb: ElasticBody) -> list:
    """3 PETSc Vecs t_i with t_i·v = ∫ρ v_i dV (kg per m of v)."""
    v = ufl.TestFunction(eb.V)
    return _vectors(eb, [eb.rho * v[i] for i in range(3)])


def rotation_functionals(eb: ElasticBody) -> list:
    """3 PETSc Vecs r_i with r_i·v = ∫ρ (skew(x)ᵀ v)_i dV = −∫ρ (x × v)_i dV (kg·m per m of v)."""
    v = ufl.TestFunction(eb.V)
    x = ufl.SpatialCoordinate(eb.mesh)
    xv = ufl.cross(x, v)
    return _vectors(eb, [-eb.rho * xv[i] for i in range(3)])


def inertia_first_order_functionals(eb: ElasticBody) -> list:
    """6 PETSc Vecs j_ab (order :data:`SYMMETRIC_PAIRS`) with j_ab·v = ∫ρ (2 x·v δ_ab − x_a v_b − v_a x_b) dV."""
    v = ufl.TestFunction(eb.V)
    x = ufl.SpatialCoordinate(eb.mesh)
    out = []
    for a, b in SYMMETRIC_PAIRS:
        f = (2.0 * ufl.dot(x, v) if a == b else 0.0) - x[a] * v[b] - v[a] * x[b]
        out.append(eb.rho * f)
    return _vectors(eb, out)
