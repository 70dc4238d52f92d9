"""Tolerances from the scale and conditioning of the quantity a test checks.

A floating-point result differs from its exact value, and from the same computation on
another processor, by round-off whose size follows from three things: the unit round-off
ε = 2.2e-16, the size of the terms that were added to make it, and the condition number
of any solve or eigenproblem on the way. A bound that leaves these out (``< 1e-10`` on a
coupling of size ‖M‖·L, say) holds on the machine that printed the measured value and
fails on one whose BLAS kernel sums in another order or with other FMA use. Every
round-off tolerance in this suite is therefore built here from the quantity's scale:

* :func:`sum_bound` — a sum, dot product or matrix product of ``n`` terms: the rigorous
  bound γ_n·Σ|terms| (Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1),
  valid for every summation order and with or without FMA, hence on every kernel.
* :func:`solve_bound` — a quantity computed from the solution of a linear system, or an
  eigenvector: relative error κ·(backward error) (Higham, §7.1), with the backward error
  of a pivoted direct factorisation (MUMPS, LAPACK) taken as :data:`BACKWARD` = 1e3·ε.
  That constant covers the element-growth and dimension factors of a stable sparse LU or
  Cholesky; MUMPS reports backward errors of 1e-16 to 1e-14 on the matrices here.
* :func:`eig_bound` — an eigenvalue of a symmetric pencil: relative error
  (backward error)·‖A‖/|λ| (Bauer–Fike / Weyl for symmetric matrices), which for the
  lowest modes of a stiffness matrix is again of the size of ε·κ.

Tests whose tolerances come from this module, and are therefore close to round-off,
carry the ``roundoff`` marker; ``make test-portability`` runs exactly that set under
several OpenBLAS kernels and thread counts, to shake out a bound that one processor
satisfies and another does not (docs/ci.md).

Tolerances that are *not* round-off (a discretisation error against a closed form, a
modal truncation error, a time-step error) come from the quantity's theory and say so in
a comment beside the assertion; they do not use this module.
"""
from __future__ import annotations

import numpy as np

__all__ = ["EPS", "BACKWARD", "SAFETY", "gamma", "sum_bound", "solve_bound", "eig_bound", "cond"]

#: Unit round-off of IEEE double precision (2**-52; numpy's machine epsilon).
EPS = float(np.finfo(np.float64).eps)

#: Backward error of a pivoted direct factorisation taken for all solves here (see the module text).
BACKWARD = 1e3 * EPS

#: Headroom on probabilistic estimates (κ from a closed-form estimate rather than computed,
#: several solves chained): a factor that keeps such bounds machine independent while
#: staying far below any modelling error a test is meant to catch.
SAFETY = 10.0


def gamma(n: int) -> float:
    """γ_n = nε / (1 − nε): the worst-case relative error factor of an n-term sum (Higham, Lemma 3.1)."""
    ne = n * EPS
    if ne >= 0.5:
        raise ValueError(f"gamma({n}): n·ε = {ne:g} is not small; the bound is meaningless")
    return ne / (1.0 - ne)


def sum_bound(n: int, scale: float) -> float:
    """Absolute round-off bound of an n-term sum whose terms have magnitudes summing to ``scale``.

    ``scale`` is Σ|x_i| (for a matrix product entry, Σ|a_ik||b_kj|); where only a norm is at
    hand, ‖a‖·‖b‖ is an upper bound of it by Cauchy–Schwarz.
    """
    return gamma(n) * abs(scale)


def solve_bound(kappa: float, scale: float = 1.0, *, backward: float = BACKWARD, safety: float = 1.0) -> float:
    """Round-off bound of a quantity of size ``scale`` obtained from a solve with condition number ``kappa``.

    The forward error of a backward-stable solve is at most κ·(backward error) relative to the
    solution (Higham, Thm 7.2); ``safety`` multiplies in where κ is an estimate rather than computed.
    """
    return safety * kappa * backward * abs(scale)


def eig_bound(norm_a: float, eigenvalue: float, *, backward: float = BACKWARD, safety: float = 1.0) -> float:
    """Relative round-off bound of a symmetric eigenvalue: backward error · ‖A‖ / |λ| (Weyl)."""
    return safety * backward * abs(norm_a) / abs(eigenvalue)


def cond(a) -> float:
    """2-norm condition number of a small dense matrix (singular values; for reduced matrices only)."""
    return float(np.linalg.cond(np.asarray(a, dtype=float)))
