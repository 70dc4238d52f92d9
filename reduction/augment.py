"""Join extra vectors (modal derivatives) to an orthogonalised set, keeping it M-orthonormal and K-diagonal.

reduction.orthogonalise re-diagonalises each kind on its own. That makes the
set K-diagonal only while at most one block is not made of eigenmodes
(eigenvectors are K-orthogonal to everything M-orthogonal to them, u^hᵀK w =
ω² u^hᵀM w = 0; two particular blocks — frm and modal derivatives — stay
K-coupled). Modal derivatives also come after frequency deselection (their
ω̄ is high by nature: membrane and axial shapes), so they are joined here:

1. each extra vector is M-normalised and projected (Gram–Schmidt in M,
   twice) against the set and the extras kept before it; one with M-norm
   ρ < ``dependence_tol`` of its own left is dropped as dependent;
2. the particular vectors of the set (kinds other than rigid and eigen) and
   the kept extras form one block J (M-orthonormal), re-diagonalised by its
   reduced eigenproblem (JᵀKJ) x = ω̄² x; new vectors J x, ascending in ω̄;
3. each new vector takes the extras' kind when the extras carry more than
   half of its M-norm² (Σ x_k² over the extra rows), else the kind of the
   set's vector with the largest share; its generator is that of its
   largest component, with the share.

Rigid and eigen vectors are passed through unchanged. The result is checked
as orthogonalise checks its own (max |ΦᵀMΦ − I|, max offdiag |ΦᵀKΦ|/max |ΦᵀKΦ|).
"""
from __future__ import annotations

import math

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError
from reduction.modeset import Dropped, ModeSet
from reduction.orthogonalise import CHECK_TOL, DEPENDENCE_TOL, gram, multi_dot, orthonormality_errors

PASS_THROUGH = ("rigid", "eigen")


def augment(modes: ModeSet, extra: ModeSet, K: PETSc.Mat, M: PETSc.Mat, *, dependence_tol: float = DEPENDENCE_TOL,
            check_tol: float = CHECK_TOL, progress=None) -> tuple[ModeSet, list[Dropped]]:
    """``modes`` (M-orthonormal, K-diagonal: orthogonalise's output) joined by ``extra``; and what was dropped."""
    if not len(extra):
        return modes, []
    m_err, k_err = orthonormality_errors(modes, K, M) if len(modes) else (0.0, 0.0)
    if not (m_err < check_tol and k_err < check_tol):
        raise InputError(f"augment: the set is not orthogonalised (max |ΦᵀMΦ − I| = {m_err:.1e}, offdiag ΦᵀKΦ "
                         f"{k_err:.1e}, tol {check_tol:.0e}): run reduction.orthogonalise first")
    mw = M.createVecLeft()
    basis = list(modes.vectors)
    kept, kept_gens, dropped = [], [], []
    for v, gen, kind in zip(extra.vectors, extra.generators, extra.kinds):
        M.mult(v, mw)
        nrm = math.sqrt(max(v.dot(mw), 0.0))
        if not nrm > 0.0:
            dropped.append(Dropped(gen, kind, "zero vector", 0.0))
            continue
        w = v.copy()
        w.scale(1.0 / nrm)
        for _ in range(2):                               # "twice is enough"
            M.mult(w, mw)
            c = multi_dot(basis + kept, mw)
            w.maxpy((-c).tolist(), basis + kept)
        M.mult(w, mw)
        rho = math.sqrt(max(w.dot(mw), 0.0))
        if not rho >= dependence_tol:
            dropped.append(Dropped(gen, kind, f"linearly dependent on the set: M-norm left after projection "
                                              f"{rho:.1e} of its own (tol {dependence_tol:.0e})", rho))
            continue
        w.scale(1.0 / rho)
        kept.append(w)
        kept_gens.append(gen)
    if progress:
        progress(f"augment: {len(extra)} {extra.kinds[0]} vectors, {len(kept)} kept, {len(dropped)} dependent")
    fixed = [i for i, k in enumerate(modes.kinds) if k in PASS_THROUGH]
    part = [i for i, k in enumerate(modes.kinds) if k not in PASS_THROUGH]
    J = [modes.vectors[i] for i in part] + kept
    J_kinds = [modes.kinds[i] for i in part] + list(extra.kinds[:1]) * len(kept)
    J_gens = [modes.generators[i] for i in part] + kept_gens
    n_set = len(part)
    vectors, kinds, freqs, gens = ([modes.vectors[i] for i in fixed], [modes.kinds[i] for i in fixed],
                                   [float(modes.frequencies_hz[i]) for i in fixed], [modes.generators[i] for i in fixed])
    if J:
        H = gram(J, K)
        theta, X = np.linalg.eigh(H)
        for col in range(len(J)):
            x = X[:, col]
            out = J[0].duplicate()
            out.zeroEntries()
            out.maxpy(x.tolist(), J)
            share = float(np.sum(x[n_set:] ** 2))
            if share > 0.5 or not n_set:
                kind = extra.kinds[0]
                main = n_set + int(np.argmax(np.abs(x[n_set:])))
            else:
                main = int(np.argmax(np.abs(x[:n_set])))
                kind = J_kinds[main]
            vectors.append(out)
            kinds.append(kind)
            freqs.append(float(np.sign(theta[col]) * math.sqrt(abs(theta[col])) / (2.0 * math.pi)))
            gens.append(f"{J_gens[main]} (joint ω̄ {col + 1} of {len(J)}, {extra.kinds[0]} share {share:.2f})")
    prov = dict(modes.provenance)
    prov.update(extra.provenance)
    prov["augment"] = {"n_extra": len(extra), "n_kept": len(kept), "joint_block": len(J),
                       "set_particular": n_set, "extra_generators": kept_gens}
    out = ModeSet(vectors, kinds, np.array(freqs), gens, "mass", prov)
    m_err, k_err = orthonormality_errors(out, K, M)
    if not (m_err < check_tol and k_err < check_tol):
        raise NumericalError(f"augment: the joined set is not orthonormal/K-diagonal: max |ΦᵀMΦ − I| = {m_err:.1e}, "
                             f"offdiag |ΦᵀKΦ|/max = {k_err:.1e} (tol {check_tol:.0e})")
    prov["augment"]["errors"] = {"mass": m_err, "stiffness_offdiagonal": k_err}
    return out, dropped
