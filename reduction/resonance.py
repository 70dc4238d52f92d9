"""The resonance guard of frequency-response modes: is ω₀ at (or within 0.1 % of) an eigenfrequency?

At an eigenfrequency ω_i the matrix K − ω₀²M of the frm solve (reduction/frm.py) is singular:
every load that excites φ_i gives u_k ≈ φ_i (φ_iᵀp_k)/(ω_i² − ω₀²), all the frm turn into
the one eigenmode, and orthogonalisation drops all but one of them as "linearly dependent"
(or as "zero", measured against the one huge vector) — measured on a free steel bar: 12 of 12
frm lost exactly at ω₁, none at 1.001 ω₁. Within the band |f₀ − f_i| ≤ ``RESONANCE_BAND``·f_i
the part of the frm outside φ_i is ~2·band of their M-norm or less, and their accuracy
falls with the amplification ω₀²/|ω_i² − ω₀²| (the condition number of the shifted solve
relative to K's own).

Where the eigenfrequency is:
* from the eigenfrequencies the caller already has (``eigen_hz``: the lowest ones, complete
  from the bottom), when they reach above the band: no extra work;
* else from Sylvester's law of inertia: the counts n₋(K − ω²M) at the two ends of the band
  (two factorisations, exact, whatever the loads) differ exactly when an eigenvalue lies in it.

The guard then moves ω₀ to ``RESONANCE_MOVE`` (1 %) below the lower end of the band — the
amplification of φ_i is then at most 1/(2·0.01) = 50, so every frm keeps ≥ 2 % of its M-norm
outside φ_i, far above orthogonalise's dependence tolerance 1e-6 — and repeats the check there,
with a :class:`NumericalWarning` naming both frequencies and the fix; ``at_resonance="keep"``
honours ω₀ and reports the amplification instead (the frm may then be dropped as dependent,
with their reason).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError, NumericalWarning
from reference.algebra.constrained import inertia_count

RESONANCE_BAND = 1e-3
RESONANCE_MOVE = 1e-2
ACTIONS = ("move", "keep")
MAX_MOVES = 20


def _count_below(K: PETSc.Mat, M: PETSc.Mat, f_hz: float, constraints, options) -> int:
    """n₋(K − (2πf)²M) on ker Cᵀ: the eigenvalues ω² below (2πf)² (rigid modes included)."""
    A = K.duplicate(copy=True)
    A.axpy(-(2.0 * math.pi * f_hz) ** 2, M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    try:
        # singular at this end (-1): an eigenvalue sits exactly there, inside the band
        return inertia_count(A, constraints, "nomo_frm_sturm_", options, singular=-1)
    finally:
        A.destroy()


def nearest_eigenfrequency(K, M, f0: float, *, eigen_hz=None, constraints=(), options=None):
    """(f_i, how) for an eigenfrequency within the band around f0 (Hz), or (None, how).

    f_i: the eigenfrequency when known from ``eigen_hz``; f0 itself when the inertia count found one
    in the band without saying where. how: "eigenfrequencies" or "inertia count".
    """
    known = np.sort(np.asarray([f for f in (eigen_hz if eigen_hz is not None else ()) if f > 0], dtype=float))
    if known.size and known[-1] >= f0 * (1.0 + RESONANCE_BAND):
        i = int(np.argmin(np.abs(known - f0)))
        return (float(known[i]) if abs(known[i] - f0) <= RESONANCE_BAND * known[i] else None), "eigenfrequencies"
    lo = _count_below(K, M, f0 * (1.0 - RESONANCE_BAND), constraints, options)
    hi = _count_below(K, M, f0 * (1.0 + RESONANCE_BAND), constraints, options)
    return (f0 if lo != hi or lo < 0 or hi < 0 else None), "inertia count"


def resonance_guard(K, M, f0: float, *, eigen_hz=None, constraints=(), at_resonance: str = "move",
                    options=None, progress=None) -> tuple[float, dict]:
    """The ω₀/2π (Hz) to use for the frm, and a report {requested_hz, used_hz, resonant_hz, ...}.

    See the module docstring. f0 > 0. Warns (NumericalWarning) when ω₀ is moved or kept at resonance.
    """
    if at_resonance not in ACTIONS:
        raise InputError(f"frm: at_resonance = {at_resonance!r} must be one of {', '.join(ACTIONS)} ('move': shift "
                         "ω₀ 1 % below an eigenfrequency it meets; 'keep': use it and report the amplification)")
    report = {"requested_hz": f0, "band": RESONANCE_BAND, "action": at_resonance, "resonant_hz": None}
    f, moves = f0, 0
    while True:
        f_res, how = nearest_eigenfrequency(K, M, f, eigen_hz=eigen_hz, constraints=constraints, options=options)
        report["checked_by"] = how
        if f_res is None:
            break
        report["resonant_hz"] = f_res if report["resonant_hz"] is None else report["resonant_hz"]
        if at_resonance == "keep":
            gap = abs(f_res ** 2 - f ** 2)
            amp = f ** 2 / gap if gap > 0 else math.inf
            report["amplification"] = amp
            msg = (f"frm: ω₀/2π = {f:.6g} Hz lies within {RESONANCE_BAND:.1%} of the eigenfrequency {f_res:.6g} Hz "
                   f"({how}); kept as asked (at_resonance='keep'): the solve amplifies that mode by "
                   f"ω₀²/|ω_i² − ω₀²| = {amp:.3g}, so the frm turn into it and may be dropped as dependent; "
                   "move ω₀ away from the eigenfrequency (or leave at_resonance='move')")
            warnings.warn(msg, NumericalWarning, stacklevel=3)
            if progress:
                progress("warning: " + msg)
            break
        moves += 1
        if moves > MAX_MOVES:
            raise NumericalError(f"frm: no ω₀ free of eigenfrequencies found below {f0:.6g} Hz after {MAX_MOVES} "
                                 f"moves of {RESONANCE_MOVE:.0%} (now {f:.6g} Hz): the spectrum is too dense there; "
                                 "give omega0 a value between two eigenfrequencies")
        f = min(f_res, f) * (1.0 - RESONANCE_BAND) * (1.0 - RESONANCE_MOVE)
    report["used_hz"] = f
    report["moves"] = moves
    if moves:
        msg = (f"frm: ω₀/2π = {f0:.6g} Hz lies within {RESONANCE_BAND:.1%} of the eigenfrequency "
               f"{report['resonant_hz']:.6g} Hz ({report['checked_by']}), where K − ω₀²M is singular and the frm "
               f"would all turn into that eigenmode; moved to {f:.6g} Hz. Give omega0 away from the "
               "eigenfrequencies (e.g. 'half-first') to choose it yourself")
        warnings.warn(msg, NumericalWarning, stacklevel=3)
        if progress:
            progress("warning: " + msg)
    return f, report
