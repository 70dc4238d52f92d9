"""The paper's Table 2 on the default anti-roll bar: models A (linear), B (prestressed)
and the geometrically nonlinear reference at point 20 for load cases 1-3.

Independent reference for the small-load claim: as the load → 0 the
nonlinear solution's first-order term is the linear one, so
u_NL(εF)/u_A(εF) → 1 with an error O(ε); the test checks ε = 1e-3 of load
case 1 to 1e-3 (the departure at full load 1 is under 10 %, so ε·that ≪ 1e-3).
For large loads the departure grows with the load, as the paper's Table 2
shows from case 1 (30 N) to case 2 (100 N): asserted as a ratio of errors.
The mesh is the default geometry at size = d (19 mm tets), which keeps the
three nonlinear runs to seconds each; the table is printed whatever it is.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import run_nomo_json

MESH = ["--set", "mesh.size=0.019"]
COMPONENTS = ("ux", "uy", "uz", "phix", "phiy", "phiz")


def p20(case, analysis, tmp_path, *extra):
    out = run_nomo_json(["reference", f"examples/reference/antiroll_bar_lc{case}.toml", "-o",
                         tmp_path / f"lc{case}-{analysis}.h5", *MESH, "--set", f"analysis.type={analysis}", *extra])
    return np.array(out["interfaces"]["p20"]["u"] + out["interfaces"]["p20"]["rot"]), out


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("table2")
    rows = {}
    for case in (1, 2, 3):
        for analysis in ("linear_static", "prestressed", "nonlinear_static"):
            rows[case, analysis] = p20(case, analysis, tmp)[0]
    return rows


def test_print_table_2(table, capsys):
    with capsys.disabled():
        print("\nanti-roll bar, point 20 (mm, rad); A and B as % error against the nonlinear reference")
        print(f"{'case':>4} {'model':<12}" + "".join(f"{c:>11}" for c in COMPONENTS))
        for case in (1, 2, 3):
            ref = table[case, "nonlinear_static"]
            scale = np.array([1e3, 1e3, 1e3, 1, 1, 1])
            print(f"{case:>4} {'nonlinear':<12}" + "".join(f"{v:11.5g}" for v in ref * scale))
            for name, key in (("A", "linear_static"), ("B", "prestressed")):
                err = (table[case, key] / ref - 1) * 100
                print(f"{case:>4} {name + ' (%)':<12}" + "".join(f"{v:11.1f}" for v in err))
    for v in table.values():
        assert np.all(np.isfinite(v))


def test_nonlinear_departs_with_the_load(table):
    """Model A's largest error on the main displacements grows with the load (case 1 -> 2)."""
    def worst(case):
        ref = table[case, "nonlinear_static"]
        main = np.abs(ref) > 0.1 * np.abs(ref[:3]).max()  # components that carry the deformation
        main[3:] = False
        return np.max(np.abs(table[case, "linear_static"][main] / ref[main] - 1))

    e1, e2 = worst(1), worst(2)
    # Geometric nonlinearity is first order in the load: e ∝ F (1 + O(e)), so e2/e1 = (100/30)(1 + O(e2))
    # = 3.3 up to ~15 % (e2 ≈ 0.14): above 2. A "departure" that did not grow with the load (a constant
    # offset between the models) gives 1.
    assert e2 > 2.0 * e1, (e1, e2)


def test_small_load_agreement(tmp_path):
    a, _ = p20(1, "linear_static", tmp_path)
    # At 1e-3 of the load the residual's round-off floor (~4e-8 N, from assembly) is above
    # the relative tolerance, so give an absolute one: 1e-7 N against a 0.03 N load.
    nl, out = p20(1, "nonlinear_static", tmp_path, "--set", "analysis.load_factor=1e-3", "--set", "analysis.steps=1",
                  "--set", "analysis.atol=1e-7")
    b, _ = p20(1, "prestressed", tmp_path)
    main = np.abs(a[:3]) > 0.1 * np.abs(a[:3]).max()
    # Theory (module docstring): the O(ε) departure is 1e-3 × (< 10 %) = 1e-4; Newton's 1e-7 N residual is
    # 3e-6 of the 0.03 N load. Round-off is NOT bounded below 1e-3 a priori: K + γCCᵀ of this mesh has
    # κ = 4.9e11 (computed once; the interface supports' γCCᵀ sets λ_max), so ε·κ = 1e-4 per solve and
    # tolerances.BACKWARD·κ = 0.1. The linear and the nonlinear run solve with nearly the same matrix, so
    # their errors largely cancel in the ratio, but that is no bound. rtol = 0: only atol counts.
    assert np.allclose(nl[:3][main] / (1e-3 * a[:3][main]), 1.0, rtol=0, atol=1e-3), nl[:3] / (1e-3 * a[:3])
    # Model B at full load 1 stays within a few % of A: stress stiffening changes the response by O(σ₀/E ×
    # (L/d)²), first order in the load; not derived for this geometry in closed form — 5 % is the paper's
    # Table 2 order for load case 1 (3.8 % on uy with this mesh).
    assert np.allclose(b[:3][main] / a[:3][main], 1.0, rtol=0, atol=0.05)
    assert max(out["newton_iterations"]) < 10
