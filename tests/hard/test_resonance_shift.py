"""Hard case 2: the frequency-response shift ω₀ at, or within 0.1 % of, an eigenfrequency.

Difficulty: K − ω₀²M is singular at an eigenfrequency ω_i; every frm then turns into φ_i and
orthogonalisation dropped all but one of them as "linearly dependent" (or as "zero" next to
the one huge vector) with no warning — on this bar, 12 of 12 frm lost exactly at ω₁.
Stable behaviour (reduction/resonance.py): the resonance is detected (from the known
eigenfrequencies, or by the inertia count when ω₀ lies above them), ω₀ is moved 1 % below
with a NumericalWarning naming both frequencies, the set stays M-orthonormal to 1e-10 and
keeps as many frm as at the paper's far shift ω₁/2 (the independent reference: there the 12
unit loads of two six-component interfaces give 12 independent frm). at_resonance="keep"
honours ω₀ and reports the amplification.

Body: a free steel bar 0.3 × 0.03 × 0.04 m, Q2 hexahedra of 30 mm (945 DOFs).
"""
from __future__ import annotations

import warnings

import pytest

from core.errors import InputError, NumericalWarning
from reduction.eigenmodes import eigenmodes
from reduction.frm import frequency_response_modes
from reduction.orthogonalise import CHECK_TOL, orthogonalise, orthonormality_errors
from reduction.resonance import RESONANCE_BAND, RESONANCE_MOVE
from reduction.unit_loads import unit_loads
from reference.components import LOAD_COMPONENTS
from tests.reduction.bodies import bar


@pytest.fixture(scope="module")
def body():
    b = bar(size=0.03, length=0.3, width=0.03, height=0.04)
    em = eigenmodes(b.K, b.M, 6, free=True, coords=b.coords, rigid=True)
    loads = unit_loads(b.interfaces, {n: LOAD_COMPONENTS for n in b.interfaces})
    return b, em, loads


def _frm(body, f0, known, **kw):
    b, em, loads = body
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fr = frequency_response_modes(b.K, b.M, loads, free=True, omega0=f0, coords=b.coords, eigen_hz=known, **kw)
    ms, dropped = orthogonalise(em.concat(fr), b.K, b.M)
    return fr, ms, dropped, [w for w in caught if issubclass(w.category, NumericalWarning)]


@pytest.fixture(scope="module")
def reference_count(body):
    """frm kept at the far shift ω₁/2: the count no resonance may reduce."""
    f1 = float(body[1].of_kind("eigen").frequencies_hz[0])
    fr, ms, dropped, caught = _frm(body, 0.5 * f1, None)
    assert not caught and not dropped
    return sum(k == "frm" for k in ms.kinds)


@pytest.mark.parametrize("index,offset,known", [(0, 0.0, True), (0, 0.0, False), (0, 0.9 * RESONANCE_BAND, True),
                                                (3, 0.0, False), (3, -0.9 * RESONANCE_BAND, False)],
                         ids=["f1-exact-known", "f1-exact-inertia", "f1+0.09%", "f4-exact-inertia", "f4-0.09%-inertia"])
def test_shift_at_resonance_is_moved_and_no_frm_is_lost(body, reference_count, index, offset, known):
    """ω₀ = f_i (1 + offset): detected, moved below with a warning; all frm kept, M-orthonormal to 1e-10."""
    b, em, loads = body
    f = em.of_kind("eigen").frequencies_hz
    f_i = float(f[index])
    fr, ms, dropped, caught = _frm(body, f_i * (1.0 + offset), f if known else None)
    res = fr.provenance["frm"]["resonance"]
    assert res["moves"] >= 1 and res["resonant_hz"] is not None
    # The moved shift lies 1 % below the band: at least 1 % from f_i, and no other eigenfrequency near it.
    assert res["used_hz"] < f_i * (1.0 - RESONANCE_MOVE)
    assert min(abs(f - res["used_hz"]) / f) > RESONANCE_BAND
    assert fr.provenance["frm"]["omega0_hz"] == res["used_hz"]
    assert len(caught) == 1
    text = str(caught[0].message)
    assert f"{f_i * (1.0 + offset):.6g} Hz" in text and "moved to" in text and "omega0" in text
    assert not dropped, [d.reason for d in dropped]
    assert sum(k == "frm" for k in ms.kinds) == reference_count
    m_err, k_err = orthonormality_errors(ms, b.K, b.M)
    assert m_err < CHECK_TOL and k_err < CHECK_TOL


def test_shift_near_but_outside_band_is_used_as_given(body):
    """ω₀ = 1.002 f₁ (twice the band away): not a resonance, used unchanged, no warning, nothing dropped."""
    f1 = float(body[1].of_kind("eigen").frequencies_hz[0])
    fr, ms, dropped, caught = _frm(body, f1 * (1.0 + 2 * RESONANCE_BAND), None)
    assert fr.provenance["frm"]["resonance"]["moves"] == 0 and not caught and not dropped
    assert fr.provenance["frm"]["omega0_hz"] == f1 * (1.0 + 2 * RESONANCE_BAND)


def test_keep_at_resonance_reports_the_amplification(body):
    """at_resonance="keep" 0.05 % above f₁: ω₀ honoured, the warning gives ω₀²/|ω₁² − ω₀²| ≈ 1/(2·5e-4) = 1000."""
    f1 = float(body[1].of_kind("eigen").frequencies_hz[0])
    f0 = f1 * (1.0 + 5e-4)
    fr, ms, dropped, caught = _frm(body, f0, body[1].of_kind("eigen").frequencies_hz, at_resonance="keep")
    res = fr.provenance["frm"]["resonance"]
    assert res["used_hz"] == f0 and res["moves"] == 0
    # f0²/(f0² − f1²) with f0 = f1(1+d): (1+d)²/(2d + d²). The difference of squares loses ~3 of 16 digits
    # to cancellation (ratio 1e3); rel 1e-6 is far above that and far below a wrong formula (d vs 2d: 2×).
    d = 5e-4
    assert res["amplification"] == pytest.approx((1 + d) ** 2 / (2 * d + d * d), rel=1e-6)
    assert len(caught) == 1 and "at_resonance='keep'" in str(caught[0].message)


def test_unknown_resonance_action_is_an_input_error(body):
    b, em, loads = body
    with pytest.raises(InputError, match="at_resonance = 'ignore'"):
        frequency_response_modes(b.K, b.M, loads, free=True, omega0=100.0, coords=b.coords, at_resonance="ignore")


def test_recipe_f_at_resonance_reports_the_moved_shift(body):
    """Model F with omega0 exactly at f₁: the recipe's frm step reports the requested and the used ω₀."""
    from reduction.recipe_f import recipe_f

    b, em, loads = body
    f1 = float(em.of_kind("eigen").frequencies_hz[0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = recipe_f(b.K, b.M, loads, 0.5 * f1, coords=b.coords, omega0=f1, omega_max_factor=None)
    step = next(s for s in res.steps if s.name == "frequency-response modes")
    assert step.detail["omega0_requested_hz"] == f1 and step.detail["resonant_hz"] == pytest.approx(f1, rel=1e-12)
    assert step.detail["omega0_hz"] < f1 * (1 - RESONANCE_MOVE)
    assert any(issubclass(w.category, NumericalWarning) for w in caught)
    assert not [d for d in res.dropped if d.kind == "frm"]
