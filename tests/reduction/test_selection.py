"""Model E: participation factors and selection.

Closed-form reference: a load state f = M φ_j on the supported body has the static
deformation u = φ_j/ω_j² exactly (K φ_j = ω_j² M φ_j + C μ on {Cᵀu = 0}), so its modal
coordinates are q = e_j/ω_j² and mode j carries the whole deformation at every point:
factor_j = 1, every other factor 0 — to round-off, bounded in the test from the solve's
condition number (tests/reduction/scales.py).
"""
from __future__ import annotations

import numpy as np
import pytest
from petsc4py import PETSc

from core.errors import InputError
from reduction.eigenmodes import eigenmodes
from reduction.selection import (
    interface_points,
    participation_factors,
    participation_shares,
    select_by_participation,
    static_deformations,
)
from tests.reduction.bodies import bar
from tests.reduction.scales import mass_min, omega_max_sq
from tests.tolerances import BACKWARD, gamma, solve_bound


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


@pytest.mark.roundoff
def test_a_load_exciting_one_mode_gives_that_mode_factor_one(held):
    b, C, em = held
    states = [_m_times(b.M, em.vectors[2]), _m_times(b.M, em.vectors[5])]
    U = static_deformations(b.K, states, constraints=C)
    w2_all = (2 * np.pi * em.frequencies_hz) ** 2
    w2 = w2_all[[2, 5]]
    # The solve K u = Mφ_j (supports held) has κ = ω_max²/ω₁² (ω₁: the lowest supported mode) in the
    # M-norm: solve_bound(κ) relative (~1e-5: ω_max²/ω₁² = 3e7 here). φ_j itself is an eigenvector with
    # SLEPc's Euclidean relative residual ρ (provenance), so u = φ_j/ω_j² − K⁻¹r/ω_j² with
    # ‖K⁻¹r‖_M <= ‖r‖_{M⁻¹}/ω₁² <= ρω_j²‖φ_j‖_M/(ω₁² λ_min(M)). Euclidean norms: × √κ(M) <= √(λ_max/λ_min)
    # of M, here with λ_max(M) <= ‖M‖_∞. A load that were not Mφ_j (a wrong M) leaves O(1).
    kappa = omega_max_sq(b.K, b.M) / w2_all[0]
    m_min = mass_min(b.M)
    rho = em.provenance["eigen"]["max_residual"]
    sqrt_kappa_m = np.sqrt(b.M.norm(PETSc.NormType.INFINITY) / m_min)
    for u, j, lam in zip(U, (2, 5), w2):     # the closed form itself: u = φ_j/ω_j²
        d = u.copy()
        d.axpy(-1.0 / lam, em.vectors[j])
        bound = sqrt_kappa_m * (solve_bound(kappa) + rho * lam / (w2_all[0] * m_min))
        assert d.norm() < bound * u.norm(), (d.norm() / u.norm(), bound)
    points = interface_points(b.interfaces["end1"])
    share = participation_shares(em, b.M, U, points)
    ok = np.isfinite(share)
    # Shares sum to 1: m ratios d_k/Σd with Σd itself a sum of m positive terms: γ_{2m+1}.
    m = len(em)
    assert np.allclose(np.nansum(share, axis=0)[ok.any(axis=0)], 1.0, rtol=gamma(2 * m + 1), atol=0)
    f = participation_factors(em, b.M, U, points)
    others = np.delete(f, [2, 5])
    print("factors", f)
    # Mode k's coordinate q_k = φ_kᵀMu is zero in exact arithmetic; the solve leaves
    # φ_kᵀ M K⁻¹ δK u = φ_kᵀδK u/ω_k², so |q_k|/q_j <= BACKWARD·ω_max²/ω_k² (M-scaled backward error,
    # q_j = 1/ω_j²), plus the eigenvector residual above (ρω_j²/(ω_k²λ_min(M))). Its share in component c
    # is |b_kc q_k| / Σ_i |b_ic q_i| <= |b_kc|/|b_jc| · |q_k|/q_j, over the components the state deforms
    # (participation_shares skips the others). ~1e-6 for the lowest mode; a selection by the wrong
    # coordinates (no M, not orthonormal) gives factors of O(0.1).
    motion = np.array([b.interfaces["end1"].motion(v) for v in em.vectors])          # (m, 6): b_cᵀφ_k
    bound = np.zeros(m)
    for s_idx, (j, lam) in enumerate(zip((2, 5), w2)):
        comps = ok[j, s_idx]                                                         # deformed components
        q_ratio = BACKWARD * omega_max_sq(b.K, b.M) / w2_all + rho * lam / (w2_all * m_min)
        ratio = (np.abs(motion[:, comps]) / np.abs(motion[j, comps])[None, :]).max(axis=1)
        bound = np.maximum(bound, q_ratio * ratio)
    # factor_j = max_c share_jc = 1 − Σ_{k≠j} share_kc on its best component: within Σ_k bound_k.
    assert f[2] == pytest.approx(1.0, abs=bound.sum()) and f[5] == pytest.approx(1.0, abs=bound.sum())
    assert np.all(others <= np.delete(bound, [2, 5])), (others, np.delete(bound, [2, 5]))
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
