"""Condition numbers of the reference models' matrices, for the round-off tolerances of tests/reference.

A helper beside the tests that use it (a candidate for tests/tolerances.py, which is shared):
:func:`bar_kappa`, a closed-form estimate for the slender bars of these tests, for tests that run
the ``nomo`` command and so have no matrix at hand; :func:`computed_kappa`, the 2-norm condition
number of a small assembled matrix, for tests that hold one.

Closed form. A bar of length L and section b × t (t ≤ b), meshed with hexahedra of degree p and
size h (n_i = ⌈d_i/h⌉ elements along each dimension d_i, node spacing h'_i = d_i/(p n_i),
N = Π(p n_i + 1) nodes), has on its free DOFs

* λ_max(K) ≈ c_p E_p max h'_i, the stiffest element mode, E_p = E(1 − ν)/((1 + ν)(1 − 2ν)) the
  P-wave modulus; c_2 = 8, c_1 = 4 (the assembled matrices of these tests have
  λ_max = 6.1–7.8 E_p h' for Q2, 2.9–3.6 E_p h' for Q1);
* λ_min(K) ≈ the Rayleigh quotient uᵀKu / uᵀu of the first bending mode φ(z) about the thin
  axis, which moves each node by φ(z_i):

      λ_min ≈ ∫ EI φ''² dz / Σ_i φ(z_i)² = EI (βL)⁴ / (N L³),   I = b t³ / 12,

  βL = 1.8751 for a cantilever, π for a bar held at both ends (pinned–pinned, or the 3-2-1
  support of inertia relief, whose six DOFs sit at the two ends).

So κ(K) ∝ (L/t)²·(L/h')²·(b/h'), as the brief's "(L/h)²·(L/t)²-ish" says. Against the computed
extreme eigenvalues (scipy eigsh, once):

    bar, mesh, support                                      estimate   computed κ
    1 m × 20 × 20 mm, Q2 of 20 mm, ν = 0, 3-2-1 (free)         5.6e7       5.4e7
    the same, clamped at one end                               4.4e8       4.3e8
    1 m × 20 × 20 mm, Q2 of 10 mm, ν = 0.3, clamped            1.6e9       1.5e9
    1 m × 10 × 10 mm, Q2 of 50 mm, ν = 0, clamped (elastica)   7.2e9       5.6e9
    0.5 m × 20 × 30 mm, Q1 of 10 mm, ν = 0.3, clamped          1.7e7       1.1e7

Interface supports (exact Cᵀu = 0) factorise K + γCCᵀ (reference/algebra/constrained.py), whose γCCᵀ
raises λ_max by up to 3.5× (the pinned column of test_buckling.py: computed 1.9e8, estimate 5.6e7);
that, and the estimate's factor-of-2 spread, is what tolerances.SAFETY = 10 covers where the
estimate is used.
"""
from __future__ import annotations

import math

import numpy as np

CANTILEVER = 1.8751040687119611   # βL of the first clamped-free bending mode (cos βL cosh βL = −1)
BOTH_ENDS = math.pi               # βL of a bar held at both ends


def bar_nodes(length: float, width: float, height: float, size: float, degree: int) -> tuple[int, float]:
    """(N, h'_max): nodes and largest node spacing of the bar builder's hexahedral mesh."""
    n_el = [max(1, math.ceil(d / size - 1e-9)) for d in (width, height, length)]
    n_nodes = math.prod(degree * n + 1 for n in n_el)
    h_node = max(d / (degree * n) for d, n in zip((width, height, length), n_el))
    return n_nodes, h_node


def bar_kappa(*, E: float, nu: float, length: float, width: float, height: float, size: float,
              degree: int = 2, beta_l: float = CANTILEVER) -> float:
    """Closed-form κ(K) = λ_max / λ_min of a slender bar's stiffness on its free DOFs (module text)."""
    n_nodes, h_node = bar_nodes(length, width, height, size, degree)
    t, b = sorted((width, height))
    ei = E * b * t**3 / 12
    e_p = E * (1 - nu) / ((1 + nu) * (1 - 2 * nu))
    lam_max = {1: 4.0, 2: 8.0}[degree] * e_p * h_node
    lam_min = ei * beta_l**4 / (n_nodes * length**3)
    return lam_max / lam_min


def computed_extremes(A, B=None, b_scale: float = 0.0) -> tuple[float, float]:
    """(λ_max, λ_min) of the symmetric positive definite A + b_scale·B (PETSc Mats, serial) on its free DOFs.

    Dirichlet DOFs (rows that hold only their diagonal) are dropped: they are decoupled
    identity rows, exact in every solve. Extreme eigenvalues by scipy's ARPACK (shift-invert
    at 0 for the smallest); for the small matrices of these tests this takes well under a second.
    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    def csr(mat):
        indptr, indices, data = mat.getValuesCSR()
        out = sp.csr_matrix((data, indices, indptr), shape=mat.getSize())
        out.eliminate_zeros()
        return out

    S = csr(A)
    free = np.nonzero(np.diff(S.indptr) > 1)[0]
    if B is not None and b_scale:
        S = S + b_scale * csr(B)
    S = S[free][:, free].tocsc()
    lam_max = spla.eigsh(S, k=1, which="LA", return_eigenvectors=False)[0]
    lu = spla.splu(S)
    inv = spla.LinearOperator(S.shape, matvec=lu.solve, dtype=float)
    lam_min = 1.0 / spla.eigsh(inv, k=1, which="LA", return_eigenvectors=False)[0]
    return float(lam_max), float(lam_min)


def computed_kappa(A, B=None, b_scale: float = 0.0) -> float:
    """2-norm κ of A + b_scale·B on its free DOFs (:func:`computed_extremes`)."""
    lam_max, lam_min = computed_extremes(A, B, b_scale)
    return lam_max / lam_min
