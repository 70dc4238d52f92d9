"""Model C for a reduced body: the St. Venant–Kirchhoff internal force in modal coordinates.

With u = Φ q (m shape vectors φ_i, q the modal coordinates), the SVK internal
force projected on the modes is a cubic polynomial (reference.svk_expansion):

    f_r(q) = Φᵀ f_int(Φ q) = K1 q + K2(q, q) + K3(q, q, q)

    f_r,a = Σ_i K1[a,i] q_i + Σ_ij K2[a,i,j] q_i q_j + Σ_ijk K3[a,i,j,k] q_i q_j q_k

K1 = ΦᵀKΦ (m × m), K2 (m × m × m), K3 (m × m × m × m); f_r has the units of
Φᵀf (N per unit of the shape amplitude: N kg^-1/2 for mass-normalised modes).
f_int derives from the strain energy W, so all three are fully symmetric
(K2 in its 3, K3 in its 4 indices) and
    W_r(q) = ½ K1 q q + ⅓ K2 q q q + ¼ K3 q q q q,
    K_T,r(q) = ∂f_r/∂q = K1 + 2 K2(q, ·) + 3 K3(q, q, ·),
    q · K3(q, q, q) = 4 W4 = ½ ∫ (HᵀH) : C : (HᵀH) ≥ 0.

**How.** The tensors are built point by point from the mode gradients at
the quadrature points of the SVK forms (reference.quadrature_gradients), not
from m³/6 + m⁴/24 assembled vectors. With e_i = sym G_i, P_ij = sym(G_iᵀ G_j)
(both as Mandel 6-vectors, so A : B is a dot product) and C the isotropic
Hooke tensor (C : A = λ tr A I + 2μ A):

    K1[i,j]        = Σ w e_i : C : e_j
    T3[a,(ij)]     = Σ w e_a : C : P_ij,                 T4[(ij),(kl)] = Σ w P_ij : C : P_kl
    K2[a,i,j]      = ½ (T3[a,(ij)] + T3[i,(aj)] + T3[j,(ai)])
    K3[a,i,j,k]    = ⅙ (T4[(ai),(jk)] + T4[(aj),(ik)] + T4[(ak),(ij)])

(from W3 = ½ Σ T3 q q q, W4 = ⅛ Σ T4 q q q q and f_r = ∂W_r/∂q). T3 and T4
over the m(m+1)/2 pairs are two matrix products per chunk of points; the
per-rank sums are added over ranks once. The same quadrature as the assembled
SVK force makes f_r(q) = Φᵀ f_int(Φq) an identity to round-off.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from core.errors import InputError, NumericalError

_SQ2 = math.sqrt(2.0)
# Mandel order of the 6 components of a symmetric 3×3 tensor (off-diagonals times √2).
_MANDEL = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
# Largest relative asymmetry of K1 accepted (it is a sum of symmetric terms: round-off).
SYMMETRY_TOL = 1e-10
# Points per chunk: bounds the (pairs × points × 6) arrays to ~ 100 MB.
CHUNK_BYTES = 100e6


@dataclass(frozen=True)
class ReducedSVK:
    """The reduced SVK internal force f_r(q) = K1 q + K2(q, q) + K3(q, q, q) (see the module docstring).

    k1: (m, m), k2: (m, m, m), k3: (m, m, m, m), fully symmetric; provenance: how they were built.
    """

    k1: np.ndarray
    k2: np.ndarray
    k3: np.ndarray
    provenance: dict = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        """Number m of modes."""
        return self.k1.shape[0]

    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n_modes,):
            raise InputError(f"reduced SVK: q has shape {q.shape}, the model has {self.n_modes} modes "
                             f"(give a vector of length {self.n_modes})")
        return q

    def quadratic(self, q) -> np.ndarray:
        """K2(q, q) (m,)."""
        q = self._q(q)
        return np.einsum("aij,i,j->a", self.k2, q, q)

    def cubic(self, q) -> np.ndarray:
        """K3(q, q, q) (m,)."""
        q = self._q(q)
        return np.einsum("aijk,i,j,k->a", self.k3, q, q, q)

    def internal_force(self, q) -> np.ndarray:
        """f_r(q) (m,)."""
        q = self._q(q)
        return self.k1 @ q + self.quadratic(q) + self.cubic(q)

    def tangent(self, q) -> np.ndarray:
        """∂f_r/∂q = K1 + 2 K2(q, ·) + 3 K3(q, q, ·) (m, m), symmetric."""
        q = self._q(q)
        return self.k1 + 2.0 * np.einsum("aij,i->aj", self.k2, q) + 3.0 * np.einsum("aijk,i,j->ak", self.k3, q, q)

    def energy(self, q) -> float:
        """W_r(q) = ½ K1qq + ⅓ K2qqq + ¼ K3qqqq (J for shapes in m per unit q)."""
        q = self._q(q)
        return float(0.5 * q @ self.k1 @ q + q @ self.quadratic(q) / 3.0 + q @ self.cubic(q) / 4.0)


def _mandel(A: np.ndarray) -> np.ndarray:
    """(..., 3, 3) symmetric -> (..., 6) Mandel components."""
    out = np.empty(A.shape[:-2] + (6,))
    for c, (i, j) in enumerate(_MANDEL):
        out[..., c] = A[..., i, j] if i == j else _SQ2 * A[..., i, j]
    return out


def _hooke(a: np.ndarray, lam: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """C : A in Mandel components, a (..., p, 6), λ, μ (p,)."""
    out = 2.0 * mu[:, None] * a
    out[..., :3] += (lam * a[..., :3].sum(axis=-1))[..., None]
    return out


def pair_index(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(I, J, P): the m(m+1)/2 pairs i <= j as arrays I, J, and the (m, m) matrix P[i, j] of pair numbers."""
    I, J = np.triu_indices(m)
    P = np.empty((m, m), dtype=np.int64)
    P[I, J] = np.arange(len(I))
    P[J, I] = np.arange(len(I))
    return I, J, P


def accumulate(chunks, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """This rank's sums (K1 (m, m), T3 (m, pairs), T4 (pairs, pairs), volume) over chunks of points.

    chunks: iterable of (G (m, p, 3, 3), w (p,), λ (p,), μ (p,)) (reference.quadrature_gradients).
    """
    I, _, pair = pair_index(m)
    npairs = len(I)
    k1 = np.zeros((m, m))
    t3 = np.zeros((m, npairs))
    t4 = np.zeros((npairs, npairs))
    volume = 0.0
    for G, w, lam, mu in chunks:
        if G.shape[0] != m:
            raise InputError(f"reduced SVK: gradients of {G.shape[0]} shapes, expected {m}")
        p = len(w)
        # Sub-chunks keep the pair arrays (npairs, p, 6) near CHUNK_BYTES.
        step = max(1, int(CHUNK_BYTES // (8 * 6 * max(npairs, 2 * m))))
        for s in range(0, p, step):
            sl = slice(s, min(s + step, p))
            g, ws, ls, ms = G[:, sl], w[sl], lam[sl], mu[sl]
            e = _mandel(0.5 * (g + np.swapaxes(g, -1, -2)))                  # (m, ps, 6)
            ce = _hooke(e, ls, ms) * ws[:, None]                                # w C:e
            flat_e, flat_ce = e.reshape(m, -1), ce.reshape(m, -1)
            k1 += flat_ce @ flat_e.T
            P = np.empty((npairs, len(ws), 6))
            for i in range(m):                                                  # pairs (i, i..m-1)
                gi, gj = g[i], g[i:]                                            # G_iᵀ G_j, 3 products
                GtG = sum(gi[None, :, k, :, None] * gj[:, :, k, None, :] for k in range(3))
                P[pair[i, i]:pair[i, i] + m - i] = _mandel(0.5 * (GtG + np.swapaxes(GtG, -1, -2)))
            flat_P = P.reshape(npairs, -1)
            t3 += flat_ce @ flat_P.T
            t4 += (_hooke(P, ls, ms) * ws[:, None]).reshape(npairs, -1) @ flat_P.T
            volume += float(ws.sum())
    return k1, t3, t4, volume


def tensors_from_sums(k1: np.ndarray, t3: np.ndarray, t4: np.ndarray) -> ReducedSVK:
    """K1, K2, K3 from the summed point integrals (see the module docstring)."""
    m = k1.shape[0]
    _, _, P = pair_index(m)
    T3 = t3[:, P]                                                 # T3[a, i, j] = t3[a, (ij)]
    k2 = 0.5 * (T3 + np.transpose(T3, (1, 0, 2)) + np.transpose(T3, (1, 2, 0)))
    T4 = t4[P[:, :, None, None], P[None, None, :, :]]            # T4[i, j, k, l] = t4[(ij), (kl)]
    k3 = (T4 + np.transpose(T4, (0, 2, 1, 3)) + np.transpose(T4, (0, 2, 3, 1))) / 6.0
    asym = float(np.abs(k1 - k1.T).max() / max(np.abs(k1).max(), 1e-300))
    if not asym < SYMMETRY_TOL:
        raise NumericalError(f"reduced SVK: K1 not symmetric: max |K1 − K1ᵀ| / max |K1| = {asym:.1e} "
                             f"(tol {SYMMETRY_TOL:.0e})")
    return ReducedSVK(0.5 * (k1 + k1.T), k2, k3)


def reduced_svk(gradients, vectors, comm, *, max_points: int = 20000, progress=None) -> ReducedSVK:
    """K1, K2, K3 of the SVK force on the span of ``vectors`` (m PETSc Vecs, the modes).

    gradients: a reference.quadrature_gradients.QuadratureGradients of the body (the quadrature of
               the SVK forms); comm: the body's communicator (mpi4py), sums are added over it.
    Collective. Provenance: n_modes, quadrature_degree, points (all ranks), volume_m3.
    """
    vectors = list(vectors)
    m = len(vectors)
    if not m:
        raise InputError("reduced SVK: no modes given (the mode set is empty)")
    if progress:
        progress(f"model C: quadratic and cubic stiffness of {m} modes ({m * (m + 1) // 2} pairs)")
    k1, t3, t4, volume = accumulate(gradients.chunks(vectors, max_points=max_points), m)
    k1, t3, t4 = (comm.allreduce(a) for a in (k1, t3, t4))
    volume = comm.allreduce(volume)
    points = comm.allreduce(int(gradients.n_points))
    red = tensors_from_sums(k1, t3, t4)
    prov = {"n_modes": m, "quadrature_degree": int(gradients.degree), "points": points, "volume_m3": volume,
            "method": "quadrature-point tensors (reduction.reduced_svk)"}
    return ReducedSVK(red.k1, red.k2, red.k3, prov)
