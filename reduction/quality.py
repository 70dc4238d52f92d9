"""How good is a mode set: frequency errors, MAC, static/frequency-response completeness, effective mass.

* ``frequency_errors(f, f_ref)``: (f_i − f_ref,i)/f_ref,i by index.
* ``mac(A, B, M=None)``: MAC_ij = (a_iᵀ W b_j)² / ((a_iᵀ W a_i)(b_jᵀ W b_j)), W = M or I.
* ``reduced_response``: the Galerkin solution in span Φ of (K − ω²M) u = p with the
  supports Cᵀu = 0 imposed on the reduced system by Lagrange multipliers
  (the paper's way for free-free modes of a supported body, section 4.2):
      [ΦᵀKΦ − ω²ΦᵀMΦ   ΦᵀC] [q]   [Φᵀp]
      [CᵀΦ              0  ] [λ] = [ 0 ],   u = Φ q.
* ``completeness_errors``: ‖u_full − Φq‖/‖u_full‖ (Euclidean 2-norm over all DOFs) for each
  unit load, u_full from one factorisation of the full constrained system.
* ``effective_mass``: for modes of a supported body, Γ_kd = φ_kᵀ M r_d with r_d the rigid motion
  that is a unit translation / rotation d at the support's reference point, m_eff,kd = Γ_kd²/(φ_kᵀMφ_k)
  (kg; kg·m² for rotations). Over all modes of a body held by Cᵀu = 0 it sums to
  r_dᵀ M r_d − [(Cᵀ M⁻¹ C)⁻¹]_dd (the M-orthogonal complement of {Cᵀu = 0} is span M⁻¹C): the
  total mass (moment of inertia about the point) less the mass the support patch carries, which
  vanishes as the mesh is refined. ``rigid_mass_matrix`` gives RᵀMR for the reference.
"""
from __future__ import annotations

import math

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError
from reduction.block_solve import DEFAULT_METHOD
from reduction.modeset import ModeSet
from reduction.orthogonalise import gram, multi_dot
from reduction.rigid_modes import rigid_mode_vecs
from reduction.static_modes import _check_loads, constrained_block_solve
from reference.algebra.constrained import ConstrainedSystem


def frequency_errors(frequencies_hz, reference_hz) -> np.ndarray:
    """Relative errors by index over the common length."""
    f = np.asarray(frequencies_hz, dtype=float)
    r = np.asarray(reference_hz, dtype=float)
    n = min(f.size, r.size)
    if n == 0:
        raise InputError("frequency errors: no frequencies to compare")
    return f[:n] / r[:n] - 1.0


def mac(a: ModeSet, b: ModeSet, M: PETSc.Mat | None = None) -> np.ndarray:
    """(len(a), len(b)) modal assurance criterion, M-weighted when M is given."""
    if M is not None:
        wb = []
        for v in b.vectors:
            y = M.createVecLeft()
            M.mult(v, y)
            wb.append(y)
        wa_norm = np.diag(gram(a.vectors, M))
    else:
        wb = list(b.vectors)
        wa_norm = np.array([v.dot(v) for v in a.vectors])
    cross = np.array([multi_dot(wb, ai) for ai in a.vectors]).reshape(len(a), len(b))
    wb_norm = np.array([v.dot(w) for v, w in zip(b.vectors, wb)])
    return cross**2 / np.outer(wa_norm, wb_norm)


# Singular values of the reduced constraint rows (as cosines between c_i and φ_j) below this are
# constraints the basis already satisfies (modes of the supported body: Cᵀφ = 0 to round-off).
CONSTRAINT_RANK_TOL = 1e-8


def reduced_system(modes: ModeSet, K: PETSc.Mat, M: PETSc.Mat, constraints=()):
    """(ΦᵀKΦ, ΦᵀMΦ, Ĉ): the reduced matrices and independent reduced constraint rows.

    Ĉ spans the rows CᵀΦ that the basis does not already satisfy: rows scaled by 1/‖c_i‖, then the
    left singular directions whose singular value (columns scaled by 1/‖φ_j‖, i.e. as cosines)
    exceeds CONSTRAINT_RANK_TOL — a basis of the supported body's own modes needs none.
    """
    constraints = list(constraints)
    Kr, Mr = gram(modes.vectors, K), gram(modes.vectors, M)
    if not constraints:
        return Kr, Mr, np.zeros((0, len(modes)))
    Cn = np.array([modes.dot(c) / c.norm() for c in constraints]).reshape(len(constraints), len(modes))
    col = np.array([v.norm() for v in modes.vectors])
    U, S, _ = np.linalg.svd(Cn / col[None, :], full_matrices=False)
    r = int(np.sum(S > CONSTRAINT_RANK_TOL))
    return Kr, Mr, U[:, :r].T @ Cn


def solve_reduced(Kr, Mr, Cr, rhs, omega_hz: float = 0.0):
    """(q, λ) of the reduced saddle-point system for rhs = Φᵀp ((m,) or (m, k))."""
    m, k = Kr.shape[0], Cr.shape[0]
    w2 = (2.0 * math.pi * omega_hz) ** 2
    A = np.zeros((m + k, m + k))
    A[:m, :m] = Kr - w2 * Mr
    A[:m, m:] = Cr.T
    A[m:, :m] = Cr
    rhs = np.asarray(rhs, dtype=float)
    b = np.zeros((m + k,) + rhs.shape[1:])
    b[:m] = rhs
    cond = np.linalg.cond(A)
    if not cond < 1e14:
        raise NumericalError(f"reduced system is singular: cond = {cond:.1e} — the modes and constraints leave a "
                             "rigid motion free (add the rigid modes, or constrain more components)")
    x = np.linalg.solve(A, b)
    return x[:m], x[m:]


def reduced_response(modes: ModeSet, K: PETSc.Mat, M: PETSc.Mat, load: PETSc.Vec, *, omega_hz: float = 0.0,
                     constraints=()):
    """(q, u = Φq, λ): the reduced (Galerkin) response to ``load`` at ω (Hz), supports by multipliers."""
    Kr, Mr, Cr = reduced_system(modes, K, M, list(constraints))
    q, lam = solve_reduced(Kr, Mr, Cr, modes.dot(load), omega_hz)
    return q, modes.combine(q), lam


def full_responses(K: PETSc.Mat, M: PETSc.Mat, loads, *, omega_hz: float = 0.0, constraints=(),
                   method: str = DEFAULT_METHOD, prefix: str = "nomo_quality_"):
    """[u]: (K − ω²M) u = p, Cᵀu = 0, for every (name, p), on one factorisation."""
    _, vecs = _check_loads(loads)
    w2 = (2.0 * math.pi * omega_hz) ** 2
    A = K.duplicate(copy=True)
    if w2:
        A.axpy(-w2, M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    system = ConstrainedSystem(A, list(constraints), prefix=prefix)
    try:
        U, _ = constrained_block_solve(system, vecs, method)
    finally:
        system.destroy()
        A.destroy()
    return U


def completeness_errors(modes: ModeSet, K: PETSc.Mat, M: PETSc.Mat, loads, *, omega_hz: float = 0.0,
                        constraints=(), full=None) -> np.ndarray:
    """‖u_full − Φq‖/‖u_full‖ per load (q: reduced response with the same supports).

    full: precomputed full responses (list of Vecs in load order), else computed here.
    A free body needs omega_hz > 0 (its static problem is singular) or constraints.
    """
    names, vecs = _check_loads(loads)
    constraints = list(constraints)
    U = full if full is not None else full_responses(K, M, loads, omega_hz=omega_hz, constraints=constraints)
    Kr, Mr, Cr = reduced_system(modes, K, M, constraints)
    Q, _ = solve_reduced(Kr, Mr, Cr, np.column_stack([modes.dot(p) for p in vecs]), omega_hz)
    errs = []
    for j, u in enumerate(U):
        e = modes.combine(Q[:, j])
        e.axpy(-1.0, u)
        errs.append(e.norm() / u.norm())
    return np.array(errs)


def rigid_motions_at(template: PETSc.Vec, coords, point) -> list[PETSc.Vec]:
    """Six rigid motions r_d: unit translations, then unit rotations about ``point`` (m)."""
    return rigid_mode_vecs(template, np.asarray(coords, dtype=float), np.asarray(point, dtype=float))


def rigid_mass_matrix(M: PETSc.Mat, coords, point) -> np.ndarray:
    """RᵀMR (6×6) for the rigid motions about ``point``: mass m I, first moments, inertia about the point."""
    return gram(rigid_motions_at(M.createVecRight(), coords, point), M)


def effective_mass(modes: ModeSet, M: PETSc.Mat, coords, point) -> np.ndarray:
    """(len(modes), 6) modal effective masses for the directions tx, ty, tz, rx, ry, rz at ``point``."""
    R = rigid_motions_at(M.createVecRight(), coords, point)
    MR = []
    for r in R:
        y = M.createVecLeft()
        M.mult(r, y)
        MR.append(y)
    gamma = np.array([multi_dot(MR, v) for v in modes.vectors]).reshape(len(modes), 6)
    norms = np.diag(gram(modes.vectors, M))
    return gamma**2 / norms[:, None]
