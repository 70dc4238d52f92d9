"""The mass and stiffness data one floating-frame body needs: the modal data file's invariants.

Body frame = the frame the modal data was computed in (the mesh origin and
axes); q = modal coordinates (kg^0.5·m for mass-normalised modes). With the
names of docs/modal-data.md (and the code names here):

==========================  ====================  ======================================
file dataset                here                  meaning
==========================  ====================  ======================================
/invariants/mass            mass                  m = ∫ρ dV (kg)
/invariants/first_moment    first_moment          S₀ = ∫ρ x dV (kg·m), body frame
/invariants/inertia         inertia               I₀ = ∫ρ (x·x I − x xᵀ) dV about the frame origin
/invariants/translational_  translational_        C_t = ∫ρ Φ dV (3, m): S(q) = S₀ + C_t q
coupling                    coupling
/invariants/rotational_     rotational_coupling   C_r = x̃ᵀMΦ = −∫ρ x × Φ dV (3, m)
coupling
/invariants/inertia_first_  inertia_first_order   I1_j = x̃ᵀMψ̃_j + (x̃ᵀMψ̃_j)ᵀ (m, 3, 3)
order
/invariants/psi_tilde_m_    psi_tilde_m_psi       G: block (j, k) = ∫ρ skew(φ_j)ᵀ φ_k = −∫ρ φ_j × φ_k (3m, m)
psi
/invariants/psi_tilde_m_    psi_tilde_m_psi_tilde P: block (i, j) = ∫ρ skew(φ_i)ᵀ skew(φ_j) (3m, 3m)
psi_tilde
/reduced/mass               modal_mass            M_qq = ΦᵀMΦ (m, m)
/reduced/stiffness          modal_stiffness       K = ΦᵀKΦ (m, m); ω² (1/s²) on the diagonal for mass-normalised modes
/reduced/damping            modal_damping         D = ΦᵀCΦ (m, m)
==========================  ====================  ======================================

so that J(q) = I₀ + Σ_j q_j I1_j + Σ_ij q_i q_j P_ij (docs/multibody.md).
A rigid body is the same object with m = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import InputError


@dataclass(frozen=True)
class BodyInertia:
    """Invariants of one body (SI units, body frame; shapes in the module docstring, m = n_modes)."""

    mass: float
    first_moment: np.ndarray            # (3,)
    inertia: np.ndarray                 # (3, 3) about the frame origin
    translational_coupling: np.ndarray  # (3, m)
    rotational_coupling: np.ndarray     # (3, m)
    inertia_first_order: np.ndarray     # (m, 3, 3)
    psi_tilde_m_psi: np.ndarray         # (3m, m)
    psi_tilde_m_psi_tilde: np.ndarray   # (3m, 3m)
    modal_mass: np.ndarray              # (m, m)
    modal_stiffness: np.ndarray         # (m, m)
    modal_damping: np.ndarray           # (m, m)

    @property
    def n_modes(self) -> int:
        """Number m of modes (0: rigid)."""
        return int(self.modal_mass.shape[0])

    @property
    def centre_of_mass(self) -> np.ndarray:
        """S₀/m (m), body frame."""
        return self.first_moment / self.mass

    @classmethod
    def rigid(cls, mass: float, centre_of_mass=(0.0, 0.0, 0.0), inertia_com=None, *, source: str = "rigid body"):
        """A rigid body: mass (kg), centre of mass (m, body frame), inertia about the centre of mass (kg·m²,
        body axes; default zero)."""
        if not (np.isfinite(mass) and mass > 0):
            raise InputError(f"{source}: mass = {mass!r} kg: must be a positive number")
        c = np.asarray(centre_of_mass, dtype=float).reshape(3)
        Ic = np.zeros((3, 3)) if inertia_com is None else np.asarray(inertia_com, dtype=float)
        if Ic.shape != (3, 3) or not np.allclose(Ic, Ic.T, rtol=1e-12, atol=1e-14 * max(1.0, np.abs(Ic).max())):
            raise InputError(f"{source}: inertia {Ic.tolist()}: must be a symmetric 3 × 3 matrix (kg·m², about the "
                             "centre of mass, body axes)")
        ev = np.linalg.eigvalsh(Ic)
        if ev[0] < -1e-12 * max(1.0, ev[-1]) or ev[2] > ev[0] + ev[1] + 1e-12 * max(1.0, ev[-1]):
            raise InputError(f"{source}: inertia has principal moments {ev.tolist()} kg·m², which no mass "
                             "distribution has (each must be >= 0 and at most the sum of the other two)")
        I0 = Ic + mass * (c @ c * np.eye(3) - np.outer(c, c))
        z = np.zeros((3, 0))
        return cls(float(mass), mass * c, I0, z, z.copy(), np.zeros((0, 3, 3)), np.zeros((0, 0)), np.zeros((0, 0)),
                   np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)))

    @classmethod
    def from_modal_data(cls, data, modes=None, *, flexible: bool = True):
        """The invariants of ``modes`` (indices into the file's modes; default all) of a ModalData.

        flexible=False: the rigid body with the file's mass, first moment and inertia (m = 0).
        """
        src = data.source or "modal data"
        sel = select_modes(data, modes)
        mass = float(data["/invariants/mass"])
        S0 = np.array(data["/invariants/first_moment"], dtype=float)
        I0 = np.array(data["/invariants/inertia"], dtype=float)
        if not flexible:
            sel = np.zeros(0, dtype=int)
        s3 = (3 * sel[:, None] + np.arange(3)[None, :]).reshape(-1)
        D = np.array(data["/reduced/damping"], dtype=float)
        inv = cls(mass, S0, I0,
                  np.array(data["/invariants/translational_coupling"], dtype=float)[:, sel],
                  np.array(data["/invariants/rotational_coupling"], dtype=float)[:, sel],
                  np.array(data["/invariants/inertia_first_order"], dtype=float)[sel],
                  np.array(data["/invariants/psi_tilde_m_psi"], dtype=float)[np.ix_(s3, sel)],
                  np.array(data["/invariants/psi_tilde_m_psi_tilde"], dtype=float)[np.ix_(s3, s3)],
                  np.array(data["/reduced/mass"], dtype=float)[np.ix_(sel, sel)],
                  np.array(data["/reduced/stiffness"], dtype=float)[np.ix_(sel, sel)],
                  D[np.ix_(sel, sel)])
        inv.check(src)
        return inv

    def check(self, source: str = "body") -> None:
        """Mass positive, modal mass symmetric positive definite, stiffness symmetric: InputError otherwise."""
        if not self.mass > 0:
            raise InputError(f"{source}: mass {self.mass} kg is not positive")
        m = self.n_modes
        if m == 0:
            return
        Mq = self.modal_mass
        if not np.allclose(Mq, Mq.T, rtol=0, atol=1e-10 * np.abs(Mq).max()):
            raise InputError(f"{source}: /reduced/mass is not symmetric (max |M − Mᵀ| = {np.abs(Mq - Mq.T).max():.3g})")
        ev = np.linalg.eigvalsh(0.5 * (Mq + Mq.T))
        if ev[0] <= 1e-12 * ev[-1]:
            raise InputError(f"{source}: /reduced/mass is not positive definite (eigenvalues {ev[0]:.3g} … "
                             f"{ev[-1]:.3g}): the modes are linearly dependent; re-run `nomo reduce`")
        K = self.modal_stiffness
        if not np.allclose(K, K.T, rtol=0, atol=1e-8 * max(np.abs(K).max(), 1.0)):
            raise InputError(f"{source}: /reduced/stiffness is not symmetric (max |K − Kᵀ| = {np.abs(K - K.T).max():.3g})")


def select_modes(data, modes) -> np.ndarray:
    """Indices of the selected modes: None (all), an int n (the first n) or a sequence of indices."""
    m = data.n_modes
    src = data.source or "modal data"
    if modes is None:
        return np.arange(m)
    if isinstance(modes, (int, np.integer)) and not isinstance(modes, bool):
        if not 0 <= modes <= m:
            raise InputError(f"{src}: modes = {modes}: the file has {m} modes; give 0 … {m} or a list of indices")
        return np.arange(int(modes))
    sel = np.asarray(list(modes), dtype=int)
    if sel.size and (sel.min() < 0 or sel.max() >= m):
        raise InputError(f"{src}: modes = {list(modes)}: indices must lie in 0 … {m - 1} (the file has {m} modes)")
    if len(set(sel.tolist())) != sel.size:
        raise InputError(f"{src}: modes = {list(modes)}: an index is repeated")
    return sel
