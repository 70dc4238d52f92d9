"""Smoke run of bench/bench_reduction.py --quick (slow: ~1 minute; speed targets are not asserted,
they need the full mesh and an idle machine)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT, _env


@pytest.mark.slow
def test_bench_reduction_quick_runs_and_checks_itself(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "bench/bench_reduction.py", "--quick", "--json", str(out)], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    assert res["n_dofs"] > 10000 and len(res["eigen"]["ours_hz"]) == 20
    assert res["eigen"]["agree"], res["eigen"]             # eigsh and SLEPc give the same frequencies
    # the block method (the default for free bodies) gives SLEPc's, to the Rayleigh-quotient agreement of the bench
    assert res["eigen"]["block_diff"] < 1e-8, res["eigen"]["block_diff"]
    assert res["frm"]["factorisations"] == 1 and res["frm"]["n_loads"] == 21
    for ranks in ("1", "2"):
        assert "error" not in res["reduce"][ranks], res["reduce"][ranks]
        assert {"setup", "assembly", "eigen", "frm", "invariants"} <= set(res["reduce"][ranks]["timings_s"])
    assert res["reduce"]["1"]["n_modes"] == res["reduce"]["2"]["n_modes"]
    assert "2 ranks vs 1" in proc.stdout
