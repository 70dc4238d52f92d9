"""M-orthonormalise and re-diagonalise a mode set (paper eq. 31-32), dropping dependent vectors.

The set is taken in blocks by kind, in the order of reduction.modeset.KINDS
(rigid, eigen, frm, static, inertia_relief, modal_derivative): eigenmodes
first, particular modes after, so that eq. 32 holds — u^h ⊥ ū^p in M (and in
K, to the eigenpairs' residual: K u^h = ω² M u^h makes u^hᵀ K ū^p = ω² u^hᵀ M ū^p = 0).

For each block, vector by vector (Gram–Schmidt in the M inner product,
projected twice — "twice is enough" — against every vector kept so far):

    w = v/‖v‖_M,   w ← w − Q (Qᵀ M w)   (twice),   ρ = ‖w‖_M

ρ is the part of v (relative to its own M-norm) outside the span of the
vectors before it: ρ < ``dependence_tol`` drops v as linearly dependent
(a duplicated load gives ρ ~ 1e-10 or less, the solves' round-off); a
vector whose M-norm is below 1e-12 of the block's largest is dropped as
zero (the static mode of a load on a supported component). Then the block
B (M-orthonormal) is re-diagonalised by its reduced eigenproblem

    (BᵀKB) x = ω̄² x   (BᵀMB = I),    new vectors B x,

which makes it K-diagonal and gives each vector its frequency ω̄ (sorted
ascending within the block). The rigid block is only orthonormalised (K r = 0:
its Ritz values are round-off). The whole set is then checked:
max |ΦᵀMΦ − I| and max offdiag |ΦᵀKΦ| / max |ΦᵀKΦ| below ``check_tol``,
else NumericalError with the measured values.
"""
from __future__ import annotations

import math

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError
from reduction.modeset import KINDS, Dropped, ModeSet

DEPENDENCE_TOL = 1e-6
CHECK_TOL = 1e-10
ZERO_TOL = 1e-12


def multi_dot(vectors, y: PETSc.Vec) -> np.ndarray:
    """[v_iᵀ y] for a list of Vecs in one reduction (petsc4py 3.18 has no Vec.mDot)."""
    if not len(vectors):
        return np.zeros(0)
    local = np.array([v.getArray(readonly=True) for v in vectors]) @ y.getArray(readonly=True)
    return y.getComm().tompi4py().allreduce(local)


def gram(vectors, A: PETSc.Mat) -> np.ndarray:
    """VᵀAV for a list of Vecs (symmetric part)."""
    m = len(vectors)
    if not m:
        return np.zeros((0, 0))
    V = np.array([v.getArray(readonly=True) for v in vectors])
    AV = np.empty_like(V)
    y = A.createVecLeft()
    for j, v in enumerate(vectors):
        A.mult(v, y)
        AV[j] = y.getArray(readonly=True)
    out = y.getComm().tompi4py().allreduce(V @ AV.T)
    return 0.5 * (out + out.T)


def orthonormality_errors(modes: ModeSet, K: PETSc.Mat, M: PETSc.Mat) -> tuple[float, float]:
    """(max |ΦᵀMΦ − I|, max offdiag |ΦᵀKΦ| / max |ΦᵀKΦ|) of a set."""
    if not len(modes):
        return 0.0, 0.0
    G = gram(modes.vectors, M)
    H = gram(modes.vectors, K)
    off = H - np.diag(np.diag(H))
    return float(np.abs(G - np.eye(len(modes))).max()), float(np.abs(off).max() / max(np.abs(H).max(), 1e-300))


def orthogonalise(modes: ModeSet, K: PETSc.Mat, M: PETSc.Mat, *, dependence_tol: float = DEPENDENCE_TOL,
                  check_tol: float = CHECK_TOL, progress=None) -> tuple[ModeSet, list[Dropped]]:
    """An M-orthonormal, K-diagonal set spanning ``modes`` (minus dependent vectors), and what was dropped.

    Frequencies: ω̄/2π (Hz) from the reduced eigenproblem of each block (0 for rigid modes).
    Generators of re-diagonalised particular blocks: "frm ω̄ 3 of 12 (frm p1.Fx at 22.5 Hz, ...)"-style
    summaries; provenance "orthogonalise" records each block's input generators and the measured errors.
    """
    if not 0 < dependence_tol < 1:
        raise InputError(f"orthogonalise: dependence_tol = {dependence_tol!r} must lie in (0, 1)")
    if not len(modes):
        raise InputError("orthogonalise: the mode set is empty")
    kept: list[PETSc.Vec] = []
    kinds, freqs, gens, dropped, blocks = [], [], [], [], []
    mw = M.createVecLeft()
    comm = mw.getComm().tompi4py()
    # This rank's rows of every vector kept so far (kept, then the block in progress): one
    # matrix product per projection instead of one reduction per vector.
    Q = np.empty((len(modes), mw.getLocalSize()))
    nq = 0
    for kind in KINDS:
        idx = [i for i, k in enumerate(modes.kinds) if k == kind]
        if not idx:
            continue
        norms = []
        for i in idx:
            M.mult(modes.vectors[i], mw)
            norms.append(math.sqrt(max(modes.vectors[i].dot(mw), 0.0)))
        biggest = max(norms)
        block = []
        block_gens = []
        for i, nrm in zip(idx, norms):
            gen = modes.generators[i]
            if not nrm > ZERO_TOL * biggest:
                dropped.append(Dropped(gen, kind, f"zero vector: M-norm {nrm:.1e} is below {ZERO_TOL:.0e} of the "
                                                  f"block's largest ({biggest:.1e})", nrm / biggest if biggest else 0.0))
                continue
            w = modes.vectors[i].copy()
            w.scale(1.0 / nrm)
            for _ in range(2):
                if nq:
                    M.mult(w, mw)
                    c = comm.allreduce(Q[:nq] @ mw.getArray(readonly=True))
                    w.setArray(w.getArray(readonly=True) - c @ Q[:nq])
            M.mult(w, mw)
            rho = math.sqrt(max(w.dot(mw), 0.0))
            if not rho >= dependence_tol:
                dropped.append(Dropped(gen, kind, f"linearly dependent on the vectors before it: M-norm left after "
                                                  f"projection {rho:.1e} of its own (tol {dependence_tol:.0e})", rho))
                continue
            w.scale(1.0 / rho)
            Q[nq] = w.getArray(readonly=True)
            nq += 1
            block.append(w)
            block_gens.append(gen)
        if not block:
            continue
        if kind == "rigid":
            new, theta = block, np.zeros(len(block))
            new_gens = block_gens
        else:
            H = gram(block, K)
            theta, X = np.linalg.eigh(H)
            new = []
            for j in range(len(block)):
                v = block[0].duplicate()
                v.zeroEntries()
                v.maxpy(X[:, j].tolist(), block)
                new.append(v)
            if kind == "eigen":
                new_gens = _eigen_generators(block_gens, X)
            else:
                new_gens = [f"{kind} ω̄ {j + 1} of {len(block)}" for j in range(len(block))]
        for j, v in enumerate(new):
            Q[nq - len(new) + j] = v.getArray(readonly=True)
        kept.extend(new)
        kinds.extend([kind] * len(new))
        freqs.extend(np.sign(theta) * np.sqrt(np.abs(theta)) / (2.0 * math.pi))
        gens.extend(new_gens)
        blocks.append({"kind": kind, "n_in": len(idx), "n_kept": len(new), "generators_in": block_gens})
        if progress:
            progress(f"orthogonalise: {kind}: {len(idx)} in, {len(new)} kept")
    out = ModeSet(kept, kinds, np.array(freqs), gens, "mass", dict(modes.provenance))
    m_err, k_err = orthonormality_errors(out, K, M)
    if not m_err < check_tol:
        raise NumericalError(f"modes not M-orthonormal after orthogonalisation: max |ΦᵀMΦ − I| = {m_err:.1e} "
                             f"(tol {check_tol:.0e})")
    if not k_err < check_tol:
        raise NumericalError(f"modes not K-diagonal after orthogonalisation: max offdiag |ΦᵀKΦ| / max |ΦᵀKΦ| = "
                             f"{k_err:.1e} (tol {check_tol:.0e}); are the eigenmodes converged (eigen residuals)?")
    prov = {**modes.provenance, "orthogonalise": {"blocks": blocks, "dependence_tol": dependence_tol,
                                                  "max_M_error": m_err, "max_K_offdiagonal": k_err,
                                                  "dropped": [d.generator for d in dropped]}}
    return ModeSet(out.vectors, out.kinds, out.frequencies_hz, out.generators, "mass", prov), dropped


def _eigen_generators(gens, X):
    """Ritz vectors of an eigen block are the eigenmodes again (X ≈ permutation): keep each one's name."""
    out = []
    for j in range(X.shape[1]):
        i = int(np.argmax(np.abs(X[:, j])))
        out.append(gens[i] if abs(X[i, j]) > 0.99 else f"eigen ω̄ {j + 1} (mix of {gens[i]}, ...)")
    return out
