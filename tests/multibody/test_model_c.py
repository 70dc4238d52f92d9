"""The second_order effect: model C's elastic terms K2(q, q) + K3(q, q, q) in the integrator.

Reference: the elastica, the inextensible cantilever under a dead tip load P: EI θ'' = −P cos θ,
θ(0) = 0, θ'(L) = 0, tip deflection w = ∫ sin θ ds, shortening u = L − ∫ cos θ ds (tests/reference/
test_nonlinear_static.py uses the same table). For α = P L² / EI = 1: w/L = 0.30172, u/L = 0.05643
(tip rotation 0.46135 rad; scipy's solve_bvp of these equations gives the same five digits). The bar
(1 m, 10 × 10 mm, ν = 0, Q2 hexahedra of 0.05 m) is reduced by `nomo reduce` in the clamped frame with
4 eigenmodes, the tip's static modes and the modal derivatives of the 4 eigenmodes, and the reduced SVK
tensors of all 17 modes; the integrator runs it quasi-statically (the load ramped over 5 s, ρ∞ = 0 and
Δt = 0.5 s: ωh ≥ 26 for every mode, where the scheme's spectral radius is ≤ 0.12, so each step divides
what is left of a vibration by 8 or more). Measured: model C w/L −0.42 %, u/L −0.84 %; the linear model
(the same modes without the effect) w/L +10.4 %, u/L = 0. The tolerance is the nodal nonlinear
reference's own, 2 % (the FE discretisation and, here, the modal truncation of the quadratic manifold);
it is a modelling tolerance, 2.4 to 5 times the measured errors and a fifth of the linear model's.
"""
from __future__ import annotations

import numpy as np
import pytest

import multibody.dynamics
from multibody import FixedJoint, GeneralizedAlpha, MarkerLoad, System, flexible_body
from tests.conftest import run_nomo
from tests.tolerances import cond, solve_bound

E, H, L = 210e9, 0.01, 1.0
EI = E * H ** 4 / 12
ELASTICA_ALPHA1 = (0.30172, 0.05643)          # (w/L, u/L)

BODY = """
title = "slender cantilever for model C in the integrator"
[mesh]
builder = "bar"
params = { length = 1.0, width = 0.01, height = 0.01 }
size = 0.05
hex = true
[element]
degree = 2
[materials]
steel = "E=210e9,nu=0.0,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
carries = "forces"
[frame]
type = "clamped"
interface = "root"
[modes]
eigen = 4
frm = ["tip"]
omega0 = 0.0
modal_derivatives = 4
[options]
second_order = true
"""


@pytest.fixture(scope="module")
def bar(tmp_path_factory):
    d = tmp_path_factory.mktemp("model_c")
    (d / "bar.toml").write_text(BODY)
    run_nomo(["reduce", d / "bar.toml", "-o", d / "bar.h5", "--quiet"])
    return str(d / "bar.h5")


def _tip(bar, second_order, alpha=1.0):
    body = flexible_body(bar, "bar", second_order=second_order)
    s = System()
    s.add_body(body)
    s.add_joint(FixedJoint("clamp", s.ground.marker("o", body.markers["root"].point), body.marker("root")))
    P = alpha * EI / L ** 2
    tip = body.marker("tip")
    s.add_force(MarkerLoad("P", tip, force=lambda t: np.array([0.0, P * min(t / 5.0, 1.0), 0.0])))
    out = {"u": lambda st: st.marker(tip).position - body.markers["tip"].point}
    res = GeneralizedAlpha(s, 0.5, rho_inf=0.0, tol=1e-9, outputs=out, monitor=None).run(8.0)
    u = res.outputs["u"]
    # settled: static equilibrium. At the ramp's end the response lags by its rate over ω, (0.33 m / 5 s) /
    # 52 rad/s = 1.3e-3 m for the slowest mode (8.35 Hz); the five steps to t = 7.5 s multiply that by
    # ρ(ωh = 26)⁵ = 0.12⁵, which leaves ~4e-8 m for the last output step; the Newton tolerance (1e-9 of the
    # 1 m size) adds less
    assert np.abs(u[-1] - u[-2]).max() < 1e-7 * L
    return u[-1][1] / L, -u[-1][2] / L, res


@pytest.mark.roundoff
def test_model_c_matches_the_elastica_and_the_linear_model_does_not(bar, monkeypatch):
    calls = {"n": 0}
    real = multibody.dynamics.second_order_force

    def counted(*a):
        calls["n"] += 1
        return real(*a)

    monkeypatch.setattr(multibody.dynamics, "second_order_force", counted)
    w_lin, u_lin, _ = _tip(bar, False)
    assert calls["n"] == 0                                   # the effect off costs nothing
    w, u, res = _tip(bar, True)
    assert calls["n"] > 0
    w_ref, u_ref = ELASTICA_ALPHA1
    assert w == pytest.approx(w_ref, rel=0.02) and u == pytest.approx(u_ref, rel=0.02), (w, u)
    # linear: 10 % too stiff-less, and no shortening: the tip's axial motion under the lateral load is zero by
    # the bar's symmetry, up to the round-off of the reduced matrices' solve, κ(K)·(backward error)·|w|
    # (κ(K) = 1.2e9 with the modal derivatives: 9e-5 m), against model C's 0.056 m
    K = flexible_body(bar, "bar").inertia.modal_stiffness
    assert w_lin / w_ref - 1.0 > 0.08 and abs(u_lin) < solve_bound(cond(K), w_lin)
    assert res.counters.rejected_steps < res.counters.steps


def test_second_order_needs_the_tensors(tmp_path):
    from core.errors import InputError

    body = tmp_path / "bar.toml"
    body.write_text(BODY.replace("second_order = true", "second_order = false").replace("modal_derivatives = 4",
                                                                                       "modal_derivatives = 0"))
    run_nomo(["reduce", body, "-o", tmp_path / "bar.h5", "--quiet"])
    with pytest.raises(InputError, match="has no /second_order/k2, k3: reduce the body with options.second_order"):
        flexible_body(str(tmp_path / "bar.h5"), "bar", second_order=True)
