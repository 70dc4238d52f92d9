"""Structural damping of a reduced model, stated in the modal data file.

* rayleigh: D = α M + β K, reduced ΦᵀDΦ = α ΦᵀMΦ + β ΦᵀKΦ (α in 1/s, β in s);
  mode i gets the damping ratio ζ_i = α/(2ω_i) + βω_i/2.
* modal: every mode of the reduced eigenproblem gets the same ratio ζ.
  With V the eigenvectors of (Φ^TKΦ) v = ω² (ΦᵀMΦ) v, Vᵀ(ΦᵀMΦ)V = I,
  D_r = (ΦᵀMΦ) V diag(2ζω_i) Vᵀ (ΦᵀMΦ) — for an M-orthonormal, K-diagonal
  basis simply diag(2ζω_i). Needs ω_i > 0 (no rigid modes in the set).
* none: D_r = 0.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import eigh

from core.errors import InputError, NumericalError


def reduced_damping(Mr: np.ndarray, Kr: np.ndarray, kind: str = "none", *, alpha: float = 0.0, beta: float = 0.0,
                    ratio: float = 0.0) -> np.ndarray:
    """D_r (m × m, N·s/m per unit modal coordinate squared, as Mr and Kr) for the given model."""
    m = Mr.shape[0]
    if kind == "none":
        return np.zeros((m, m))
    if kind == "rayleigh":
        return alpha * Mr + beta * Kr
    if kind == "modal":
        if m == 0:
            return np.zeros((0, 0))
        lam, V = eigh(Kr, Mr)
        if lam.min() <= 0.0:
            raise NumericalError(f"modal damping: the reduced eigenproblem has eigenvalue {lam.min():.3e} <= 0 "
                                 "(a rigid-body mode in the set?); use rayleigh damping or remove rigid modes")
        A = Mr @ V
        D = A @ np.diag(2.0 * ratio * np.sqrt(lam)) @ A.T
        return 0.5 * (D + D.T)
    raise InputError(f"damping type {kind!r}: must be none, rayleigh or modal")
