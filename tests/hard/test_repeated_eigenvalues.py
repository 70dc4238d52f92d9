"""Hard case 4: repeated eigenvalues (a square section: two bending modes per frequency).

Difficulty: a repeated eigenvalue has a whole eigenspace, and any M-orthonormal basis of it is
an equally right answer; the solver's choice depends on start vectors, shifts and the rank
count (measured: single modes of the square bar differ by 1e-3..1e-2 between 1 and 2 ranks,
their pair's subspace by 1e-13). Asking for n modes where the n-th eigenvalue is repeated
returned part of an eigenspace: a mode set that depends on the solver's arbitrary choice.

Stable behaviour: reduction.eigen.complete_cluster returns the rest of an eigenspace that n
cuts; degenerate modes are compared by principal (subspace) angles in the M inner product —
here against dense LAPACK on the same matrices, a second method — and a test shows that a
single-mode MAC comparison would reject a right answer (docs/mode-sets.md says so).

Body: a free steel bar 0.3 × 0.03 × 0.03 m, Q2 hexahedra of 30 mm (symmetric mesh: the pairs
are repeated to round-off).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from reduction.eigen import CLUSTER_TOL
from reduction.eigenmodes import eigenmodes
from tests.reduction.bodies import bar


@pytest.fixture(scope="module")
def square():
    return bar(size=0.03, length=0.3, width=0.03, height=0.03)


def _dense(A) -> np.ndarray:
    n = A.getSize()[0]
    return A.getValues(range(n), range(n))


def _m_angles(X, Y, M) -> np.ndarray:
    """Principal angles (rad) between span X and span Y in the M inner product (columns M-orthonormal)."""
    s = np.linalg.svd(X.T @ M @ Y, compute_uv=False)
    return np.arccos(np.clip(s, -1.0, 1.0))


def _mac(x, y, M) -> float:
    return float((x @ M @ y) ** 2 / ((x @ M @ x) * (y @ M @ y)))


def test_asking_for_one_mode_returns_the_whole_pair(square):
    em = eigenmodes(square.K, square.M, 1, free=True, coords=square.coords)
    assert len(em) == 2
    f = em.frequencies_hz
    assert abs(f[1] - f[0]) <= CLUSTER_TOL * f[0]
    three = eigenmodes(square.K, square.M, 3, free=True, coords=square.coords)
    assert len(three) == 4                      # the third mode is the first of the second pair


def test_degenerate_modes_agree_by_subspace_not_by_mode(square):
    em = eigenmodes(square.K, square.M, 2, free=True, coords=square.coords)
    Phi = np.array([v.getArray() for v in em.vectors]).T           # (N, 2), M-orthonormal
    K, M = _dense(square.K), _dense(square.M)
    lam, X = scipy.linalg.eigh(K, M, subset_by_index=[6, 7])       # after the six rigid modes; XᵀMX = I
    w2 = (2 * math.pi * em.frequencies_hz) ** 2
    # Both methods are backward stable: eigenvalues agree to ~β·(ω_max/ω)² ≈ 1e-9; 1e-7 is wide.
    assert np.allclose(lam, w2, rtol=1e-7, atol=0)
    # Subspace: the eigenvector error is residual/gap to the next distinct eigenvalue (a factor 2.6
    # away), residuals 1e-10 (SLEPc) and round-off (LAPACK): 1e-6 rad is wide, and a wrong space is O(1).
    assert _m_angles(Phi, X, M).max() < 1e-6
    # Another basis of the same eigenspace (45° rotation) is an equally right answer; single-mode MAC
    # against it falls to ~0.5 for each mode, so a MAC ≥ 0.99 test would reject it — subspaces do not.
    c = math.sqrt(0.5)
    rotated = Phi @ np.array([[c, -c], [c, c]])
    assert _m_angles(rotated, Phi, M).max() < 1e-6
    macs = [_mac(rotated[:, j], Phi[:, j], M) for j in range(2)]
    assert max(macs) < 0.51, macs
