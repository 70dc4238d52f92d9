"""Hard case 7: a prestress near the buckling load (model B).

Difficulty: K + K_geo(σ₀) stays positive definite up to the critical load, so the stiffened
solve succeeds and answers with a deflection amplified by 1/(1 − r) (r = load / critical
load): on this 1 m column a 115.6 m tip deflection at r = 0.999999 and a side deflection
amplified 98.6× at r = 0.99, both with exit 0 and no word. Stable behaviour
(reference/analyses/prestressed.py): above r = 0.9 a NumericalWarning gives r and the
amplification; at r ≥ 1 − 0.1 % (and above the critical load) a NumericalError names r and
the buckling factor.

Column: examples/reference/euler_buckling.toml (steel 20 × 20 mm, L = 1 m, ν = 0, Q2
hexahedra of 20 mm, clamped at z = 0). The independent reference for r is the buckling
analysis of the same mesh (the critical factor λ₁ of a unit compressive tip force, itself
within 1e-3 of Engesser's column, tests/reference/test_buckling.py); the deflection below
the warning threshold is checked against the beam-column closed form.
"""
from __future__ import annotations

import math
import warnings

import pytest
from mpi4py import MPI

from core.errors import NumericalError, NumericalWarning
from reference.analyses import buckling, prestressed
from reference.case import load_case
from reference.model import build_model

CASE = "examples/reference/euler_buckling.toml"
E, H, L, P = 210e9, 0.02, 1.0, 1.0
EI = E * H**4 / 12


def _model(tmp_path, axial: float, side: float, analysis: str):
    text = open(CASE).read().replace("force = [0.0, 0.0, -1.0]", f"force = [0.0, {side}, {-axial}]")
    text = text.replace('type = "buckling"\nn = 4', f'type = "{analysis}"')
    path = tmp_path / f"{analysis}_{axial:.6g}.toml"
    path.write_text(text)
    return build_model(load_case(str(path)), MPI.COMM_WORLD)


@pytest.fixture(scope="module")
def critical(tmp_path_factory):
    """λ₁ of a unit compressive tip force on this mesh (N): the critical load."""
    res = buckling.run(_model(tmp_path_factory.mktemp("buck"), 1.0, 0.0, "buckling"))
    return res.summary["buckling_factors"][0]


def _prestressed(tmp_path, axial, side=P):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = prestressed.run(_model(tmp_path, axial, side, "prestressed"))
    return res, [w for w in caught if issubclass(w.category, NumericalWarning)]


def test_half_the_critical_load_is_silent_and_right(tmp_path, critical):
    """r = 0.5: no warning, no ratio computed; the side deflection is the compressed beam-column's."""
    res, caught = _prestressed(tmp_path, 0.5 * critical)
    assert not caught and res.summary["critical_load_ratio"] is None
    k = math.sqrt(0.5 * critical / EI)
    w = P / (0.5 * critical * k) * (math.tan(k * L) - k * L)
    # 1.5e-3: shear flexibility and Q2 discretisation, as tests/reference/test_prestressed.py derives.
    assert res.final_interfaces()["tip"]["u"][1] == pytest.approx(w, rel=1.5e-3)


@pytest.mark.parametrize("r", [0.95, 0.99])
def test_above_nine_tenths_warns_with_the_load_factor(tmp_path, critical, r):
    """0.9 < r < 0.999: a NumericalWarning naming r and the amplification 1/(1 − r)."""
    res, caught = _prestressed(tmp_path, r * critical)
    # K_geo is linear in the load, so r = N/λ₁ exactly; both factors are eigenvalues solved to a residual
    # of 1e-10, within √κ(K)·tol = 2e-6 of exact ones (tests/reference/test_buckling.py): 1e-5 relative.
    assert res.summary["critical_load_ratio"] == pytest.approx(r, rel=1e-5)
    assert len(caught) == 1
    text = str(caught[0].message)
    assert f"{r:.4g} of the critical" in text and f"{1 / (1 - r):.3g}" in text and "nonlinear_static" in text


@pytest.mark.parametrize("r", [0.999999, 1.2])
def test_at_or_above_the_critical_load_is_an_error(tmp_path, critical, r):
    """r = 0.999999 (the 115.6 m tip deflection) and r = 1.2: NumericalError with r and the factor."""
    with pytest.raises(NumericalError, match=rf"{r:.7g} of the critical"):
        _prestressed(tmp_path, r * critical)
