"""Floating-frame inertia invariants of a body and a mode set.

With the deformation u = Φq in the body frame (x from the mesh origin), the
kinetic energy of a floating-frame body needs the integrals below (Shabana's
inertia shape integrals; Exudyn's ObjectFFRFreducedOrder reads them by the
names in brackets). Φ_t = kron(1_n, I₃) (n × rigid translations), x̃ stacks
skew(x_k) node by node (3n × 3), Ψ̃ (3n × 3m) holds for mode j the node-wise
skews of φ_j in columns 3j … 3j+2 (column 3j+k = φ_j × e_k at every node),
and M is the consistent mass matrix of the unconstrained body:

==========================  ============  =====================================  ===================
name                        shape         formula                                Exudyn
==========================  ============  =====================================  ===================
mass                        ()            ∫ρ dV  (UFL)                           totalMass
first_moment                (3,)          ∫ρ x dV  (UFL)                         totalMass·chiU
inertia                     (3, 3)        ∫ρ (x·x I − x xᵀ) dV  (UFL)            inertiaLocal
translational_coupling      (3, m)        Φ_tᵀ M Φ = ∫ρ Φ dV                     mPhitTPsi
rotational_coupling         (3, m)        x̃ᵀ M Φ = −∫ρ x × Φ dV                 mXRefTildePsi
inertia_first_order         (m, 3, 3)     x̃ᵀMψ̃_j + (x̃ᵀMψ̃_j)ᵀ                   from mXRefTildePsiTilde
psi_tilde_m_psi             (3m, m)       Ψ̃ᵀ M Φ   (block j,k = ∫ρ skew(φ_j)ᵀ φ_k)  mPsiTildePsi
psi_tilde_m_psi_tilde       (3m, 3m)      Ψ̃ᵀ M Ψ̃  (block i,j = ∫ρ skew(φ_i)ᵀ skew(φ_j))  mPsiTildePsiTilde
phit_m_psi_tilde            (3, 3m)       Φ_tᵀ M Ψ̃                              mPhitTPsiTilde
xref_tilde_m_psi_tilde      (3, 3m)       x̃ᵀ M Ψ̃                               mXRefTildePsiTilde
modal_mass                  (m, m)        Φᵀ M Φ                                 massMatrixReduced
modal_stiffness             (m, m)        Φᵀ K Φ                                 stiffnessMatrixReduced
==========================  ============  =====================================  ===================

so that S(q) = S + C_t q, I(q) = I + Σ_j q_j I1_j + Σ_ij q_i q_j (Ψ̃ᵀMΨ̃)_ij.
The node-wise terms are computed with M and the nodal interpolant x_I of
the position; the rigid terms (mass, first moment, inertia) and the
couplings also from the UFL forms of reference/inertia_forms.py: the two
agree to rounding when x lies in the displacement space (element degree ≥
geometry order) and :attr:`Invariants.consistency` records the measured
differences either way.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from petsc4py import PETSc

from reduction.modeset import ModeSet
from reference.elasticity import ElasticBody
from reference.inertia_forms import (
    SYMMETRIC_PAIRS,
    inertia_first_order_functionals,
    rigid_inertia,
    rotation_functionals,
    translation_functionals,
)


@dataclass(frozen=True)
class Invariants:
    """The invariants of one body and mode set (replicated on every rank); SI units, shapes in the table above."""

    mass: float
    first_moment: np.ndarray
    inertia: np.ndarray
    translational_coupling: np.ndarray
    rotational_coupling: np.ndarray
    inertia_first_order: np.ndarray
    psi_tilde_m_psi: np.ndarray
    psi_tilde_m_psi_tilde: np.ndarray
    phit_m_psi_tilde: np.ndarray
    xref_tilde_m_psi_tilde: np.ndarray
    modal_mass: np.ndarray
    modal_stiffness: np.ndarray
    # Rigid terms from M and the nodal interpolant of x (what Exudyn computes from the same M).
    nodal_mass_matrix: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))   # Φ_tᵀ M Φ_t
    nodal_first_moment: np.ndarray = field(default_factory=lambda: np.zeros(3))       # Φ_tᵀ M x_I
    nodal_inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))       # x̃ᵀ M x̃
    consistency: dict = field(default_factory=dict)

    @property
    def centre_of_mass(self) -> np.ndarray:
        """S / m, in m."""
        return self.first_moment / self.mass

    @property
    def n_modes(self) -> int:
        """Number m of modes."""
        return self.modal_mass.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        """{name: array} of every invariant (the modal data file's /invariants group)."""
        names = ("mass", "first_moment", "inertia", "translational_coupling", "rotational_coupling",
                 "inertia_first_order", "psi_tilde_m_psi", "psi_tilde_m_psi_tilde", "phit_m_psi_tilde",
                 "xref_tilde_m_psi_tilde", "nodal_mass_matrix", "nodal_first_moment", "nodal_inertia")
        out = {n: np.asarray(getattr(self, n), dtype=float) for n in names}
        out["centre_of_mass"] = self.centre_of_mass
        return out


def nodewise_cross(values: np.ndarray, k: int) -> np.ndarray:
    """Node-wise v × e_k of a node-major array (3n,) -> (3n,): column k of skew(v_node) for every node."""
    v = values.reshape(-1, 3)
    out = np.zeros_like(v)
    # v × e_x = (0, v_z, −v_y); v × e_y = (−v_z, 0, v_x); v × e_z = (v_y, −v_x, 0)
    if k == 0:
        out[:, 1], out[:, 2] = v[:, 2], -v[:, 1]
    elif k == 1:
        out[:, 0], out[:, 2] = -v[:, 2], v[:, 0]
    else:
        out[:, 0], out[:, 1] = v[:, 1], -v[:, 0]
    return out.reshape(-1)


def _gram(M: PETSc.Mat, columns: np.ndarray, comm) -> np.ndarray:
    """Uᵀ M U for the local rows U (n_local × k) of distributed columns; the same on every rank."""
    x = M.createVecRight()
    y = M.createVecLeft()
    k = columns.shape[1]
    local = np.empty((k, k))
    for j in range(k):
        x.setArray(columns[:, j])
        M.mult(x, y)
        local[:, j] = columns.T @ y.getArray(readonly=True)
    x.destroy()
    y.destroy()
    out = np.empty_like(local)
    comm.Allreduce(local, out)
    return 0.5 * (out + out.T)  # M is symmetric; remove rounding asymmetry


def floating_frame_invariants(eb: ElasticBody, modes: ModeSet, M: PETSc.Mat, K: PETSc.Mat) -> Invariants:
    """All invariants of ``modes`` on body ``eb``.

    M, K: the consistent mass and stiffness of the *unconstrained* body (no
    Dirichlet rows), distributed like the mode vectors. Collective on the
    mesh's communicator.
    """
    comm = eb.mesh.comm
    m = len(modes)
    X = eb.owned_node_coordinates().reshape(-1)
    n_loc = X.size
    Phi = modes.local_array() if m else np.zeros((n_loc, 0))
    if Phi.shape[0] != n_loc:
        raise ValueError(f"invariants: mode vectors have {Phi.shape[0]} local rows, the body {n_loc}")
    cols = [np.tile(np.eye(3)[k], n_loc // 3) for k in range(3)]          # Φ_t
    cols += [nodewise_cross(X, k) for k in range(3)]                      # x̃
    cols += [Phi[:, j] for j in range(m)]                                 # Φ
    cols += [nodewise_cross(Phi[:, j], k) for j in range(m) for k in range(3)]  # Ψ̃
    cols.append(X)                                                        # x_I (first moment)
    U = np.column_stack(cols)
    G = _gram(M, U, comm)
    t, r, p, pt = slice(0, 3), slice(3, 6), slice(6, 6 + m), slice(6 + m, 6 + 4 * m)
    xt = 6 + 4 * m
    mass, S, inertia = rigid_inertia(eb)
    A = G[r, pt]  # x̃ᵀ M Ψ̃ (3 × 3m)
    I1 = np.empty((m, 3, 3))
    for j in range(m):
        B = A[:, 3 * j: 3 * j + 3]
        I1[j] = B + B.T
    inv = Invariants(
        mass=mass, first_moment=S, inertia=inertia,
        translational_coupling=G[t, p].copy(), rotational_coupling=G[r, p].copy(),
        inertia_first_order=I1, psi_tilde_m_psi=G[pt, p].copy(), psi_tilde_m_psi_tilde=G[pt, pt].copy(),
        phit_m_psi_tilde=G[t, pt].copy(), xref_tilde_m_psi_tilde=A.copy(),
        modal_mass=G[p, p].copy(), modal_stiffness=modes.project(K) if m else np.zeros((0, 0)),
        nodal_mass_matrix=G[t, t].copy(), nodal_first_moment=G[t, xt].copy(), nodal_inertia=G[r, r].copy(),
    )
    object.__setattr__(inv, "consistency", _consistency(eb, modes, inv))
    return inv


def frame_coupling(inv: Invariants) -> tuple[float, float]:
    """(max |C_t,ij| / (√m ‖φ_j‖_M), max |C_r,ij| / (√(x̃ᵀMx̃)_ii ‖φ_j‖_M)): 0 in the Buckens (mean-axis) frame.

    Each ratio is a cosine (Cauchy–Schwarz in the M inner product: |aᵀMb| ≤ ‖a‖_M ‖b‖_M
    with a = Φ_t e_i or x̃ e_i), so it lies in [0, 1] whatever the mode scaling.
    """
    if inv.n_modes == 0:
        return 0.0, 0.0
    norms = np.sqrt(np.abs(np.diag(inv.modal_mass)))
    ct = np.abs(inv.translational_coupling) / (np.sqrt(np.diag(inv.nodal_mass_matrix))[:, None] * norms[None, :])
    cr = np.abs(inv.rotational_coupling) / (np.sqrt(np.diag(inv.nodal_inertia))[:, None] * norms[None, :])
    return float(ct.max()), float(cr.max())


def _consistency(eb: ElasticBody, modes: ModeSet, inv: Invariants) -> dict[str, float]:
    """Relative differences between the M-based terms and the UFL forms (rounding, ~1e-14, when x ∈ V)."""
    def rel(a, b, scale):
        return float(np.abs(np.asarray(a) - np.asarray(b)).max(initial=0.0) / scale)

    length = np.sqrt(np.trace(inv.inertia) / inv.mass)  # a radius of gyration, m
    out = {
        "mass": rel(np.diag(inv.nodal_mass_matrix), inv.mass, inv.mass),
        "first_moment": rel(inv.nodal_first_moment, inv.first_moment, inv.mass * length),
        "inertia": rel(inv.nodal_inertia, inv.inertia, inv.mass * length ** 2),
    }
    if len(modes):
        tf, rf, jf = translation_functionals(eb), rotation_functionals(eb), inertia_first_order_functionals(eb)
        Ct = np.array([[f.dot(v) for v in modes.vectors] for f in tf])
        Cr = np.array([[f.dot(v) for v in modes.vectors] for f in rf])
        I1 = np.empty((len(modes), 3, 3))
        for k, (a, b) in enumerate(SYMMETRIC_PAIRS):
            vals = [jf[k].dot(v) for v in modes.vectors]
            I1[:, a, b] = I1[:, b, a] = vals
        for f in (*tf, *rf, *jf):
            f.destroy()
        # Cauchy–Schwarz bounds of each term (they vanish for elastic free-free modes, so no relative scale).
        phi = np.sqrt(np.abs(np.diag(inv.modal_mass))).max()
        out["translational_coupling"] = rel(Ct, inv.translational_coupling, np.sqrt(inv.mass) * phi)
        out["rotational_coupling"] = rel(Cr, inv.rotational_coupling, np.sqrt(inv.mass) * length * phi)
        out["inertia_first_order"] = rel(I1, inv.inertia_first_order, 2 * np.sqrt(inv.mass) * length * phi)
    return out
