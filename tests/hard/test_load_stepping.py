"""Hard case 8: a load that a full Newton step cannot take (geometrically nonlinear statics).

Difficulty: the elastica at α = PL²/EI = 6 (examples/reference/elastica.toml with load_factor
3: a 1 m, 10 × 10 mm steel cantilever, tip deflection 0.74 L) in one load step. From the
straight beam, Newton's first iterate is the linear solution (a 2.8 m tip deflection) and
needs ~19 iterations back; with a budget of 6 iterations the full step fails. Stable behaviour
(reference/analyses/nonlinear_static.py): the increment is halved and grown back until the
full load is reached, with the same equilibrium as 20 even steps; where cutting is not allowed
far enough, the ConvergenceError gives the failed and the last converged load factors and the
residual history.
"""
from __future__ import annotations

import pytest

from tests.conftest import run_nomo, run_nomo_json

CASE = "examples/reference/elastica.toml"
L = 1.0
W_ALPHA6 = 0.74457          # Mattiasson (1981), tip deflection w/L at α = 6 (the case file's header)


def _run(tmp_path, *settings):
    args = ["reference", CASE, "-o", tmp_path / "r.h5", "--set", "analysis.load_factor=3"]
    for s in settings:
        args += ["--set", s]
    return args


def test_one_step_too_large_is_cut_back_and_converges(tmp_path):
    """steps = 1 with 6 Newton iterations: the step is cut, then grows back; λ = 3 reached, the elastica's w."""
    one = run_nomo_json(_run(tmp_path, "analysis.steps=1", "analysis.max_iterations=6"))
    assert one["load_factor"] == 3.0 and one["step_cuts"] > 0 and one["steps"] > 1
    even = run_nomo_json(_run(tmp_path, "analysis.steps=20"))
    w1, w20 = one["interfaces"]["tip"]["u"][1], even["interfaces"]["tip"]["u"][1]
    # 2 %: Q2 on 20 elements against the elastica, as tests/reference/test_nonlinear_static.py.
    assert w1 / L == pytest.approx(W_ALPHA6, rel=2e-2)
    # Both paths end at the same discrete equilibrium, each to ‖R‖ ≤ rtol·‖f‖ = 1e-9 · 1050 N; the
    # tip moves by at most that force times the cantilever's flexibility L³/3EI = 1.9e-3 m/N
    # (2e-9 m); 1e-6 relative leaves a factor of 500 for the deformed tangent's flexibility.
    assert w1 == pytest.approx(w20, rel=1e-6)


def test_no_room_to_cut_names_the_last_converged_load_factor(tmp_path):
    """4 iterations and 2 cuts cannot reach λ = 0.75: the error names it, the last converged λ and the history."""
    proc = run_nomo(_run(tmp_path, "analysis.steps=1", "analysis.max_iterations=4", "analysis.max_step_cuts=2"),
                    check=False)
    assert proc.returncode == 1, proc.stderr
    msg = proc.stderr
    assert "λ = 0.75 after 2 step cut(s)" in msg and "residual history" in msg, msg
    assert "last converged load factor λ = 0 of 3 (0 converged step(s))" in msg, msg
    assert "Traceback" not in msg
