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

The integrals are exact for affine cells at the quadrature degrees of
reference.quadrature ("rigid_inertia": ρ x xᵀ has degree 2; "body_load": ρ x v
has degree p + 1). reduction/invariants.py applies the
functionals (assembled as vectors) to mode sets.
"""
from __future__ import annotations

import dolfinx
import numpy as np
import ufl

from reference import dolfinx_compat as dfx
from reference import quadrature
from reference.components import skew
from reference.elasticity import ElasticBody

# The six independent (a, b) entries of a symmetric 3×3 tensor, in this order.
SYMMETRIC_PAIRS = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


def rigid_inertia(eb: ElasticBody, degree: int | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """(m in kg, S (3,) in kg·m, I (3, 3) in kg·m² about the origin), the same on every rank.

    One compiled form ∫ρ (c₀ + c·x + x·(C x)) dV with constant weights c₀, c, C gives all ten integrals.
    """
    x = ufl.SpatialCoordinate(eb.mesh)
    c0 = dolfinx.fem.Constant(eb.mesh, dfx.SCALAR(0.0))
    c = dolfinx.fem.Constant(eb.mesh, np.zeros(3, dtype=dfx.SCALAR))
    C = dolfinx.fem.Constant(eb.mesh, np.zeros((3, 3), dtype=dfx.SCALAR))
    form = dfx.form(eb.rho * (c0 + ufl.dot(c, x) + ufl.dot(x, ufl.dot(C, x)))
                    * quadrature.dx(eb, "rigid_inertia", degree))
    comm = eb.mesh.comm

    def integral(w0=0.0, w=np.zeros(3), W=np.zeros((3, 3))) -> float:
        c0.value = w0
        c.value[:] = w
        C.value[:] = W
        return comm.allreduce(dolfinx.fem.assemble_scalar(form))

    m = integral(1.0)
    S = np.array([integral(w=np.eye(3)[i]) for i in range(3)])
    inertia = np.empty((3, 3))
    for a, b in SYMMETRIC_PAIRS:
        E = np.outer(np.eye(3)[a], np.eye(3)[b])
        # ρ (x·x δ_ab − x_a x_b) = ρ x·(W x) with W = δ_ab I − sym(e_a e_bᵀ)
        inertia[a, b] = inertia[b, a] = integral(W=(np.eye(3) if a == b else 0.0) - 0.5 * (E + E.T))
    return m, S, inertia


class BodyLoad:
    """The compiled linear form ∫ρ (a₀ + A x)·v dV; :meth:`assemble` gives its Vec for any a₀ (3,), A (3, 3).

    One form serves every functional below and the inertia loads of reference/unit_geometric_stiffness.py.
    """

    def __init__(self, eb: ElasticBody, degree: int | None = None):
        x = ufl.SpatialCoordinate(eb.mesh)
        v = ufl.TestFunction(eb.V)
        self.a0 = dolfinx.fem.Constant(eb.mesh, np.zeros(3, dtype=dfx.SCALAR))
        self.A = dolfinx.fem.Constant(eb.mesh, np.zeros((3, 3), dtype=dfx.SCALAR))
        self.form = dfx.form(eb.rho * ufl.inner(self.a0 + ufl.dot(self.A, x), v) * quadrature.dx(eb, "body_load", degree))

    def assemble(self, a0=(0.0, 0.0, 0.0), A=((0.0,) * 3,) * 3):
        """The Vec of ∫ρ (a₀ + A x)·v dV (a₀ in m/s², A in 1/s² give N)."""
        self.a0.value[:] = np.asarray(a0, dtype=float)
        self.A.value[:] = np.asarray(A, dtype=float)
        return dfx.assemble_vector(self.form)


def translation_functionals(eb: ElasticBody, degree: int | None = None) -> list:
    """3 PETSc Vecs t_i with t_i·v = ∫ρ v_i dV (kg per m of v)."""
    load = BodyLoad(eb, degree)
    return [load.assemble(a0=np.eye(3)[i]) for i in range(3)]


def rotation_functionals(eb: ElasticBody, degree: int | None = None) -> list:
    """3 PETSc Vecs r_i with r_i·v = ∫ρ (skew(x)ᵀ v)_i dV = −∫ρ (x × v)_i dV (kg·m per m of v)."""
    # −(x × v)·e_i = −(e_i × x)·v = (A x)·v with A = −skew(e_i)
    load = BodyLoad(eb, degree)
    return [load.assemble(A=-skew(np.eye(3)[i])) for i in range(3)]


def inertia_first_order_functionals(eb: ElasticBody, degree: int | None = None) -> list:
    """6 PETSc Vecs j_ab (order :data:`SYMMETRIC_PAIRS`) with j_ab·v = ∫ρ (2 x·v δ_ab − x_a v_b − v_a x_b) dV."""
    # 2 x·v δ_ab − x_a v_b − v_a x_b = (A x)·v with A = 2 δ_ab I − e_b e_aᵀ − e_a e_bᵀ
    load = BodyLoad(eb, degree)
    out = []
    for a, b in SYMMETRIC_PAIRS:
        E = np.outer(np.eye(3)[b], np.eye(3)[a])
        out.append(load.assemble(A=(2.0 * np.eye(3) if a == b else 0.0) - E - E.T))
    return out
