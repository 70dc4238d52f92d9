"""Equations of motion of floating-frame bodies, evaluated for a group of bodies at once.

Per body (docs/multibody.md has the derivation): configuration r (frame
origin, inertial, m), p (unit quaternion, A = A(p) body -> inertial), q
(modal coordinates); velocities w = (v = ṙ inertial, ω body frame, q̇).
With S(q) = S₀ + C_t q, J(q) = I₀ + Σ q_j I1_j + Σ q_i q_j P_ij,
H_j = ∂J/∂q_j = I1_j + Σ_k q_k (P_jk + P_kj) and M_ωq = −(C_r + Σ_j q_j G_j):

    M(q, A) = [ m I      −A S̃        A C_t  ]
              [ S̃ Aᵀ      J(q)       M_ωq   ]
              [ C_tᵀAᵀ    M_ωqᵀ      M_qq   ]

    h_v = A (ω̃ ω̃ S + 2 ω̃ C_t q̇)
    h_ω = ω̃ J ω + J̇ ω + ω̃ M_ωq q̇,          J̇ ω = Σ_j q̇_j H_j ω
    h_q,j = −½ ωᵀ H_j ω + 2 Σ_k ωᵀ G_jk q̇_k

    M ẇ + h + K q + D q̇ = f_gravity + f_applied − Gᵀλ

G_jk is block (j, k) of psi_tilde_m_psi (−∫ρ φ_j × φ_k, antisymmetric in
j, k: the Coriolis force of the modes does no work). Gravity g (inertial):
f_v = m g, f_ω = S × (Aᵀg), f_q = C_tᵀ Aᵀ g.

A :class:`BodyGroup` holds bodies with the same number of modes and the same
effects, stacked along a leading axis, so that one set of numpy calls serves
all of them (a chain of equal panels costs about what one panel costs).
The effect terms are the module-level functions ``elastic_force`` (bodies
with modes), ``second_order_force`` (model C), ``damping_force`` and
``gravity_force``: a group calls them only when the effect is on.
"""
from __future__ import annotations

import numpy as np

from multibody.rotations import cross as _cross
from multibody.rotations import quaternion_to_matrix, skew


def elastic_force(K: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Modal elastic force K q (nb, m) of modal stiffness matrices K (nb, m, m); flexible bodies only."""
    return (K @ q[..., None])[..., 0]


def second_order_force(K2: np.ndarray, K3: np.ndarray, q: np.ndarray):
    """Model C's elastic terms K2(q, q) + K3(q, q, q) (nb, m) and their tangent 2 K2(q, ·) + 3 K3(q, q, ·)
    (nb, m, m) of reduced SVK tensors K2 (nb, m, m, m), K3 (nb, m, m, m, m) (fully symmetric)."""
    K2q = np.einsum("bijk,bk->bij", K2, q)
    K3qq = np.einsum("bijkl,bk,bl->bij", K3, q, q)
    f = np.einsum("bij,bj->bi", K2q + K3qq, q)
    return f, 2.0 * K2q + 3.0 * K3qq


def damping_force(D: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Structural damping D q̇ (nb, m) of modal damping matrices D (nb, m, m)."""
    return (D @ qd[..., None])[..., 0]


def gravity_force(mg: np.ndarray, S: np.ndarray, Ct: np.ndarray, A: np.ndarray, g: np.ndarray,
                  out: np.ndarray) -> None:
    """Subtract the generalized gravity force from ``out`` (nb, 6 + m): m g, S × Aᵀg, C_tᵀAᵀg; mg (nb, 3)."""
    gb = g @ A                                            # Aᵀ g (body frame), (nb, 3)
    out[:, 0:3] -= mg
    out[:, 3:6] -= _cross(S, gb)
    if Ct.shape[2]:
        out[:, 6:] -= (gb[:, None, :] @ Ct)[:, 0, :]


class BodyGroup:
    """Bodies with m modes each and the same effects; x and w blocks of the group are contiguous.

    x block of body b: (r, p, q) = 7 + m numbers; w block: (v, ω, q̇) = 6 + m.
    """

    def __init__(self, bodies, x_offset: int, w_offset: int, gravity=None):
        self.bodies = list(bodies)
        nb = len(self.bodies)
        m = self.bodies[0].n_modes
        self.nb, self.m, self.n, self.nx = nb, m, 6 + m, 7 + m
        self.x_slice = slice(x_offset, x_offset + nb * self.nx)
        self.w_slice = slice(w_offset, w_offset + nb * self.n)
        inv = [b.inertia for b in self.bodies]
        st = lambda name: np.array([getattr(i, name) for i in inv], dtype=float)  # noqa: E731
        self.mass = st("mass")
        self.S0 = st("first_moment")
        self.I0 = st("inertia")
        self.Ct = st("translational_coupling").reshape(nb, 3, m)
        self.Cr = st("rotational_coupling").reshape(nb, 3, m)
        self.I1 = st("inertia_first_order").reshape(nb, m, 3, 3)
        self.P = st("psi_tilde_m_psi_tilde").reshape(nb, 3 * m, 3 * m)
        # G3[b, j, a, k] = psi_tilde_m_psi[b, 3j + a, k]; G2 its (m, 3m) view for Σ_j q_j G_j
        self.G3 = st("psi_tilde_m_psi").reshape(nb, m, 3, m)
        self.G2 = self.G3.reshape(nb, m, 3 * m)
        self.Mqq = st("modal_mass").reshape(nb, m, m)
        self.K = st("modal_stiffness").reshape(nb, m, m)
        self.damped = bool(self.bodies[0].damping) and m > 0
        self.D = st("modal_damping").reshape(nb, m, m) if self.damped else None
        self.second_order = self.bodies[0].second_order is not None and m > 0
        if self.second_order:
            self.K2 = np.array([b.second_order[0] for b in self.bodies])
            self.K3 = np.array([b.second_order[1] for b in self.bodies])
        self.tangent = None          # 2 K2(q) + 3 K3(q, q) (nb, m, m) of the last evaluation (second order only)
        self.gravity = None if gravity is None else np.asarray(gravity, dtype=float)
        # P as (nb, 9m, m) with rows (j, a, c) and columns k: Σ_k q_k P_jk is one matmul
        self._Pk = np.ascontiguousarray(self.P.reshape(nb, m, 3, m, 3).transpose(0, 1, 2, 4, 3)).reshape(nb, 9 * m, m)
        self._mCr = -self.Cr
        self._mg = None if self.gravity is None else self.mass[:, None] * self.gravity[None, :]
        self.M = np.zeros((nb, self.n, self.n))
        for k in range(3):
            self.M[:, k, k] = self.mass
        if m:
            self.M[:, 6:, 6:] = self.Mqq

    def key(self):
        """(m, damped, second_order) of the group's bodies: the effects they share."""
        return (self.m, self.damped, self.second_order)

    # ------------------------------------------------------------ views
    def x_blocks(self, x: np.ndarray) -> np.ndarray:
        """The group's part of x as a view (nb, 7 + m): rows (r, p, q) of each body."""
        return x[self.x_slice].reshape(self.nb, self.nx)

    def w_blocks(self, w: np.ndarray) -> np.ndarray:
        """The group's part of w as a view (nb, 6 + m): rows (v, ω, q̇) of each body."""
        return w[self.w_slice].reshape(self.nb, self.n)

    # ------------------------------------------------------------ evaluation
    def _mass(self, xb: np.ndarray):
        """A, S, J, H, M_ωq and M at the configuration blocks xb; fills self.M."""
        nb, m = self.nb, self.m
        A = quaternion_to_matrix(xb[:, 3:7])
        M = self.M
        H = Mwq = None
        if m:
            q = xb[:, 7:]
            qc = q[:, :, None]
            S = self.S0 + (self.Ct @ qc)[:, :, 0]
            Pq = (self._Pk @ qc).reshape(nb, m, 3, 3)                 # Σ_k q_k P_jk
            I1q = self.I1 + Pq
            J = self.I0 + (q[:, None, :] @ I1q.reshape(nb, m, 9)).reshape(nb, 3, 3)
            H = I1q + Pq.transpose(0, 1, 3, 2)
            Mwq = self._mCr - (q[:, None, :] @ self.G2).reshape(nb, 3, m)
            ACt = A @ self.Ct
            M[:, 0:3, 6:] = ACt
            M[:, 6:, 0:3] = ACt.transpose(0, 2, 1)
            M[:, 3:6, 6:] = Mwq
            M[:, 6:, 3:6] = Mwq.transpose(0, 2, 1)
        else:
            S = self.S0
            J = self.I0
        ASk = A @ skew(-S)
        M[:, 0:3, 3:6] = ASk
        M[:, 3:6, 0:3] = ASk.transpose(0, 2, 1)
        M[:, 3:6, 3:6] = J
        return A, S, J, H, Mwq, M

    def evaluate(self, x: np.ndarray, w: np.ndarray, wd: np.ndarray, res: np.ndarray):
        """Write M ẇ + h + K q + D q̇ − f_gravity into res[w_slice]; return (A (nb, 3, 3), M (nb, n, n)).

        M is this group's own array, overwritten by the next call.
        """
        xb = x[self.x_slice].reshape(self.nb, self.nx)
        wb = w[self.w_slice].reshape(self.nb, self.n)
        out = res[self.w_slice].reshape(self.nb, self.n)
        A, S, J, H, Mwq, M = self._mass(xb)
        om = wb[:, 3:6]
        out[:] = (M @ wd[self.w_slice].reshape(self.nb, self.n, 1))[:, :, 0]
        Jw = (J @ om[:, :, None])[:, :, 0]
        if self.m:
            qd = wb[:, 6:]
            qdc = qd[:, :, None]
            # h_v = A ω × (ω × S + 2 C_t q̇); h_ω = ω × (J ω + M_ωq q̇) + Σ_j q̇_j H_j ω
            hv_b = _cross(om, _cross(om, S) + 2.0 * (self.Ct @ qdc)[:, :, 0])
            Hw = (H @ om[:, None, :, None])[:, :, :, 0]                 # (nb, m, 3): H_j ω
            hw = _cross(om, Jw + (Mwq @ qdc)[:, :, 0]) + (qd[:, None, :] @ Hw)[:, 0, :]
            Gqd = (self.G3 @ qd[:, None, :, None])[:, :, :, 0]          # (nb, m, 3): Σ_k G_jk q̇_k
            hq = ((2.0 * Gqd - 0.5 * Hw) @ om[:, :, None])[:, :, 0]
            out[:, 0:3] += (A @ hv_b[:, :, None])[:, :, 0]
            out[:, 3:6] += hw
            out[:, 6:] += hq + elastic_force(self.K, xb[:, 7:])
            if self.second_order:
                f2, self.tangent = second_order_force(self.K2, self.K3, xb[:, 7:])
                out[:, 6:] += f2
            if self.damped:
                out[:, 6:] += damping_force(self.D, qd)
        else:
            out[:, 0:3] += (A @ _cross(om, _cross(om, S))[:, :, None])[:, :, 0]
            out[:, 3:6] += _cross(om, Jw)
        if self.gravity is not None:
            gravity_force(self._mg, S, self.Ct, A, self.gravity, out)
        return A, M

    # ------------------------------------------------------------ quantities
    def mass_matrices(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A (nb, 3, 3), M (nb, n, n)) at configuration x (copies)."""
        A, _, _, _, _, M = self._mass(self.x_blocks(x))
        return A, M.copy()

    def momenta(self, x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M w (nb, n), A): linear momentum (inertial), angular momentum about r (body frame), modal momenta."""
        A, M = self.mass_matrices(x)
        return (M @ self.w_blocks(w)[:, :, None])[:, :, 0], A

    def first_moments(self, x: np.ndarray) -> np.ndarray:
        """S(q) (nb, 3), body frame."""
        xb = self.x_blocks(x)
        if self.m:
            return self.S0 + (self.Ct @ xb[:, 7:, None])[:, :, 0]
        return self.S0.copy()
