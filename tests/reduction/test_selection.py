"""Model E: participation factors and selection.

Closed-form reference: a load state f = M φ_j on the supported body has the static
deformation u = φ_j/ω_j² exactly (K φ_j = ω_j² M φ_j + C μ on {Cᵀu = 0}), so its modal
coordinates are q = e_j/ω_j² and mode j carries the whole deformation at every point:
factor_j = 1, every other factor 0 (to the eigenvectors' M-orthogonality, ~1e-12).
"""
from __future__ import annotations

import numpy as np
import pytest

from meshes.errors import InputError
from reduction.eigenmodes import eigenmodes
from reduction.selection import (interface_points, participation_factors, participation_shares,
                                 select_by_participation, static_deformations)
from tests.reduction.bodies import bar


@pytest.fixture(scope="module")
def held():
    b = bar()
    C = b.interfaces["end0"].columns
    em = eigenmodes(b.K, b.M, 8, free=False, constraints=C)
    return b, C, em


def _m_times(M, v):
    y = M.createVecLeft()
    M.mult(v, y)
    return y


def test_a_load_exciting_one_mode_gives_that_mode_factor_one(held):
    b, C, em = held
    states = [_m_times(b.M, em.vectors[2]), _m_times(b.M, em.vectors[5])]
    U = static_deformations(b.K, states, constraints=C)
    w2 = (2 * np.pi * em.frequencies_hz[[2, 5]]) ** 2
    for u, j, lam in zip(U, (2, 5), w2):     # the closed form itself: u = φ_j/ω_j²
        d = u.copy()
        d.axpy(-1.0 / lam, em.vectors[j])
        assert d.norm() < 1e-9 * u.norm()
    points = interface_points(b.interfaces["end1"])
    share = participation_shares(em, b.M, U, points)
    ok = np.isfinite(share)
    assert np.allclose(np.nansum(share, axis=0)[ok.any(axis=0)], 1.0, rtol=1e-12)   # shares sum to 1
    f = participation_factors(em, b.M, U, points)
    others = np.delete(f, [2, 5])
    print("factors", f)
    assert f[2] == pytest.approx(1.0, abs=1e-8) and f[5] == pytest.approx(1.0, abs=1e-8)
    assert others.max() < 1e-8
    kept, dropped = select_by_participation(em, f, threshold=0.01)
    assert kept.generators == (em.generators[2], em.generators[5])
    assert len(dropped) == 6 and "below the threshold 0.01" in dropped[0].reason


def test_select_by_count_keeps_original_order_and_rigid_modes():
    b = bar()
    em = eigenmodes(b.K, b.M, 5, free=True, coords=b.coords, rigid=True)
    f = np.array([np.nan] * 6 + [0.1, 0.5, 0.05, 0.3, 0.2])
    kept, dropped = select_by_participation(em, f, count=3)
    assert kept.kinds[:6] == ("rigid",) * 6
    assert kept.generators[6:] == (em.generators[7], em.generators[9], em.generators[10])
    assert [d.generator for d in dropped] == [em.generators[6], em.generators[8]]
    with pytest.raises(InputError, match="count"):
        select_by_participation(em, f, count=9)
    with pytest.raises(InputError, match="threshold"):
        select_by_participation(em, f, threshold=2.0)


def test_participation_needs_an_orthonormal_set(held):
    b, C, em = held
    raw = em.subset([0, 1])
    scaled = type(raw)([v * 2.0 for v in raw.vectors], raw.kinds, raw.frequencies_hz, raw.generators)
    with pytest.raises(InputError, match="M-orthonormal"):
        participation_factors(scaled, b.M, [raw.vectors[0]], interface_points(b.interfaces["end1"]))
