"""Deselect vectors of an orthogonalised set: by frequency, or by modal contribution (paper Step 6, eq. 33).

* ``deselect_by_frequency``: drop vectors with ω̄ > ω_max (FEMBS's maximum
  frequency; the paper takes ω_max = 6 ω_a for the anti-roll bar).
* ``deselect_by_contribution``: a unit modal load at the upper frequency of
  interest ω_a drives an M-orthonormal mode of frequency ω̄_k, modal damping D, to

      q̄_k = 1 / √((ω̄_k² − ω_a²)² + (2 D ω̄_k ω_a)²)          (eq. 33, as printed garbled)

  The contribution we compare with a threshold is q̄_k relative to the static
  amplitude of a mode at the edge of the range of interest, 1/ω_a²:

      c_k = ω_a² q̄_k = 1 / √((η_k⁻² − 1)² + (2 D / η_k)²),   η_k = ω_a/ω̄_k.

  (The ratio to the mode's *own* static value 1/ω̄_k², the dynamic amplification
  1/√((1 − η²)² + (2Dη)²), tends to 1 for every stiff mode and cannot tell a stiff
  frm from a soft one; c_k is the amplitude shown in the paper's Fig. 5, made
  dimensionless.) Stiff vectors have c_k ≈ (ω_a/ω̄_k)²: ω̄ = 6 ω_a gives
  c = 1/35 ≈ 0.029, the paper's "negligible" example, so min_contribution = 0.03
  and ω_max = 6 ω_a agree. Damping assumption: modal damping D = 0.02 (light
  structural damping of a steel or aluminium structure) unless given; D only
  matters near resonance (η ≈ 1), where vectors are kept anyway.

Both return (ModeSet, [Dropped]) and touch only the kinds given (default: the
particular modes — frm, static, inertia relief, modal derivatives; eigenmodes
are chosen by the 2 ω_a rule, rigid modes are never dropped).
"""
from __future__ import annotations

import math

import numpy as np

from core.errors import InputError
from reduction.modeset import Dropped, ModeSet

DEFAULT_DAMPING = 0.02
PARTICULAR = ("frm", "static", "inertia_relief", "modal_derivative")


def _check(modes: ModeSet, kinds) -> np.ndarray:
    sel = np.array([k in kinds for k in modes.kinds], dtype=bool)
    f = modes.frequencies_hz
    if np.any(sel & ~np.isfinite(f)):
        bad = [g for g, s, x in zip(modes.generators, sel, f) if s and not np.isfinite(x)]
        raise InputError(f"deselect: vectors without a frequency ({', '.join(bad[:3])}...): orthogonalise the set "
                         "first (reduction.orthogonalise), which gives every vector its ω̄")
    return sel


def deselect_by_frequency(modes: ModeSet, f_max_hz: float, *, kinds=PARTICULAR) -> tuple[ModeSet, list[Dropped]]:
    """Drop the vectors of ``kinds`` whose frequency ω̄/2π exceeds f_max_hz (Hz)."""
    if not (math.isfinite(f_max_hz) and f_max_hz > 0):
        raise InputError(f"deselect: f_max_hz = {f_max_hz!r} must be a positive frequency in Hz")
    sel = _check(modes, kinds)
    keep, dropped = [], []
    for i, (s, f) in enumerate(zip(sel, modes.frequencies_hz)):
        if s and f > f_max_hz:
            dropped.append(Dropped(modes.generators[i], modes.kinds[i],
                                   f"frequency {f:.5g} Hz above ω_max/2π = {f_max_hz:.5g} Hz", float(f)))
        else:
            keep.append(i)
    return modes.subset(keep), dropped


def modal_contribution(frequencies_hz, f_a_hz: float, damping: float = DEFAULT_DAMPING) -> np.ndarray:
    """c_k = ω_a²/√((ω̄_k² − ω_a²)² + (2Dω̄_kω_a)²) for each frequency (dimensionless; see module doc)."""
    if not (math.isfinite(f_a_hz) and f_a_hz > 0):
        raise InputError(f"modal contribution: f_a_hz = {f_a_hz!r} must be a positive frequency in Hz")
    if not (0 <= damping < 1):
        raise InputError(f"modal contribution: damping = {damping!r} must be a modal damping ratio in [0, 1)")
    w = 2.0 * math.pi * np.asarray(frequencies_hz, dtype=float)
    wa = 2.0 * math.pi * f_a_hz
    with np.errstate(divide="ignore"):
        return wa**2 / np.sqrt((w**2 - wa**2) ** 2 + (2.0 * damping * w * wa) ** 2)


def deselect_by_contribution(modes: ModeSet, f_a_hz: float, *, min_contribution: float,
                             damping: float = DEFAULT_DAMPING, kinds=PARTICULAR) -> tuple[ModeSet, list[Dropped]]:
    """Drop the vectors of ``kinds`` whose modal contribution at f_a_hz is below ``min_contribution``."""
    if not (math.isfinite(min_contribution) and min_contribution > 0):
        raise InputError(f"deselect: min_contribution = {min_contribution!r} must be a positive number "
                         "(e.g. 0.03: about ω̄ > 6 ω_a)")
    sel = _check(modes, kinds)
    c = modal_contribution(modes.frequencies_hz, f_a_hz, damping)
    keep, dropped = [], []
    for i, s in enumerate(sel):
        if s and c[i] < min_contribution:
            dropped.append(Dropped(modes.generators[i], modes.kinds[i],
                                   f"modal contribution {c[i]:.3g} at {f_a_hz:.4g} Hz (ω̄/2π = "
                                   f"{modes.frequencies_hz[i]:.5g} Hz, D = {damping}) below {min_contribution:.3g}",
                                   float(c[i])))
        else:
            keep.append(i)
    return modes.subset(keep), dropped
