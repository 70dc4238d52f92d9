"""Frequency-response modes (paper eq. 30): (K − ω₀² M) φ_k = p_k for every unit load p_k.

* ω₀ = ω₁/2 by default (``omega0="half-first"``, the paper's Step 2: far from
  the first eigenfrequency ω₁, whose mode the frm would turn into, and from
  0, where they turn into rigid-body motion), or a given frequency in Hz.
  ω₁ is the first elastic eigenfrequency of the body as it is (free, or
  supported); pass ``first_hz`` when it is known, else one eigenpair is computed.
* One factorisation of K − ω₀²M for all loads, solved as one block (MUMPS
  multiple right-hand sides, reduction.block_solve). For a free body and
  0 < ω₀ < ω₁ the matrix is nonsingular and indefinite (the six rigid
  modes give −ω₀²): MUMPS's symmetric LDLᵀ (PETSc "cholesky" on a matrix not
  flagged SPD) factorises it; its negative-pivot count (Sylvester's law of
  inertia: the number of eigenvalues ω² < ω₀²) is recorded — 6 for a free
  body at ω₀ = ω₁/2, 0 for a supported one.
* Supported bodies with interface supports: the same with Cᵀφ = 0 held
  exactly (reference.algebra.constrained.ConstrainedSystem on K − ω₀²M).
* ω₀ = 0: static modes (supported) or inertia-relief modes (free), see
  reduction.static_modes.
* ω₀ at or within 0.1 % of an eigenfrequency (K − ω₀²M singular, every frm turning
  into that eigenmode): reduction.resonance moves ω₀ 1 % below it with a warning, or keeps
  it (``at_resonance="keep"``) and reports the amplification; provenance "frm"/"resonance".

The modes come out unnormalised (m per N, or per N·m), frequencies nan:
orthogonalise gives them their ω̄.
"""
from __future__ import annotations

import math

import numpy as np
from petsc4py import PETSc

from core.errors import InputError
from reduction.block_solve import DEFAULT_METHOD
from reduction.eigenmodes import eigenmodes
from reduction.modeset import ModeSet
from reduction.resonance import resonance_guard
from reduction.static_modes import _check_loads, constrained_block_solve, inertia_relief_modes, static_modes
from reference.algebra.constrained import ConstrainedSystem


def excitation_hz(omega0, first_hz: float | None) -> float:
    """ω₀/2π in Hz: ``"half-first"`` -> first_hz/2, a number -> itself (>= 0)."""
    if isinstance(omega0, str):
        if omega0 != "half-first":
            raise InputError(f"frm: omega0 = {omega0!r} must be 'half-first' or a frequency in Hz (>= 0)")
        if first_hz is None or not first_hz > 0:
            raise InputError(f"frm: omega0='half-first' needs the first eigenfrequency first_hz > 0, got {first_hz!r}")
        return 0.5 * float(first_hz)
    f = float(omega0)
    if not (math.isfinite(f) and f >= 0.0):
        raise InputError(f"frm: omega0 = {omega0!r} Hz must be a finite frequency >= 0 (or 'half-first')")
    return f


def frequency_response_modes(K: PETSc.Mat, M: PETSc.Mat, loads, *, free: bool, omega0="half-first",
                             first_hz: float | None = None, coords=None, constraints=(),
                             method: str = DEFAULT_METHOD, options: dict | None = None, prefix: str = "nomo_frm_",
                             eigen_hz=None, at_resonance: str = "move", progress=None) -> ModeSet:
    """Frequency-response modes (kind "frm") for the unit loads [(name, Vec)].

    free:        the body is unsupported (K, M without supports; needs ``coords`` for ω₀ = 0 or for
                 computing ω₁).
    omega0:      "half-first" (ω₁/2) or the excitation frequency in Hz; 0 gives static modes
                 (supported) or inertia-relief modes (free) instead.
    first_hz:    ω₁/2π if known (skips an eigen solve).
    constraints: interface supports of a supported body (Vecs c_i, c_iᵀφ = 0).
    method:      "matsolve" (one block solve) or "loop" (reduction.block_solve).
    eigen_hz:    the body's lowest eigenfrequencies (Hz) where known, for the resonance check
                 (reduction.resonance; without them, or above them, an inertia count does it).
    at_resonance: "move" (ω₀ moved 1 % below an eigenfrequency it meets, with a warning) or "keep".
    Provenance "frm": omega0_hz, rule, first_hz, n_loads, factorisations, eigen_solves (for ω₁),
    negative_pivots (the inertia count of the factor, when MUMPS reports it).
    """
    names, vecs = _check_loads(loads)
    constraints = list(constraints)
    if free and constraints:
        raise InputError("frm: a free body takes no `constraints` (free=False for a supported body)")
    eigen_solves = 0
    if isinstance(omega0, str) and omega0 == "half-first" and first_hz is None:
        if free and coords is None:
            raise InputError("frm: omega0='half-first' on a free body needs `coords` (to deflate the rigid modes "
                             "when computing ω₁) or `first_hz`")
        first = eigenmodes(K, M, 1, free=free, coords=coords, constraints=constraints, prefix=prefix + "eigen_",
                           progress=progress)
        first_hz = float(first.frequencies_hz[0])
        eigen_solves = 1
    if first_hz is not None and eigen_hz is None:
        eigen_hz = [first_hz]          # the lowest elastic one: all a shift below it needs
    f0 = excitation_hz(omega0, first_hz)
    rule = "half-first" if isinstance(omega0, str) else "given"
    if f0 == 0.0:
        modes = (inertia_relief_modes(K, M, loads, coords=coords, method=method, options=options, progress=progress)
                 if free else
                 static_modes(K, loads, constraints=constraints, method=method, options=options, progress=progress))
        return modes
    f0, resonance = resonance_guard(K, M, f0, eigen_hz=eigen_hz, constraints=constraints,
                                    at_resonance=at_resonance, options=options, progress=progress)
    w2 = (2.0 * math.pi * f0) ** 2
    if progress:
        progress(f"frm: {len(vecs)} unit loads at ω₀/2π = {f0:.4g} Hz ({rule}), one factorisation")
    A = K.duplicate(copy=True)
    A.axpy(-w2, M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    system = ConstrainedSystem(A, constraints, prefix=prefix, options=options)
    try:
        U, _ = constrained_block_solve(system, vecs, method)
        nfact = system.solver.n_factorisations
        negative = system.solver.negative_pivots()
    finally:
        system.destroy()
        A.destroy()
    prov = {"frm": {"omega0_hz": f0, "rule": rule, "first_hz": first_hz, "n_loads": len(vecs),
                    "n_constraints": len(constraints), "factorisations": nfact, "eigen_solves": eigen_solves,
                    "block_method": method, "negative_pivots": negative, "resonance": resonance}}
    return ModeSet(U, ("frm",) * len(U), np.full(len(U), np.nan), tuple(f"frm {n} at {f0:.4g} Hz" for n in names),
                   "none", prov)
