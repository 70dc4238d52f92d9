"""`nomo demo` (what `make demo` runs) completes and writes what it says."""
from __future__ import annotations

import json

from tests.conftest import run_nomo


def test_demo_runs_end_to_end(tmp_path):
    out = tmp_path / "demo"
    proc = run_nomo(["demo", "-o", out])
    assert "blas" in proc.stdout and "dolfinx" in proc.stdout  # the system header
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rigid_modes"] == 6
    f = summary["panel_frequencies_hz"]
    assert len(f) == 12 and all(a <= b for a, b in zip(f, f[1:])) and f[0] > 1.0
    for name in ("panel", "yoke", "antiroll_bar"):
        assert (out / f"{name}.msh").stat().st_size > 0
    assert (out / "panel-modes.xdmf").exists() and (out / "panel-modes.h5").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".nomo-tmp")]
