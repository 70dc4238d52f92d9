"""`nomo demo` (what `make demo` runs) completes and writes what it says (shortened to 2 s here; the full
500 s run is `make demo` itself and bench/bench_deployment.py)."""
from __future__ import annotations

import json

import pytest

from tests.conftest import run_nomo
from tests.tolerances import gamma


def test_demo_runs_end_to_end(tmp_path):
    out = tmp_path / "demo"
    proc = run_nomo(["demo", "-o", out, "--t-end", "2"])
    assert "blas" in proc.stdout and "dolfinx" in proc.stdout  # the system header
    assert "final hinge angles [deg]" in proc.stdout
    # the phases: the reductions with their form compilation (JIT) apart, and the simulation
    assert "phases: modal data" in proc.stdout and "form compilation, JIT" in proc.stdout, proc.stdout[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    # the end of the step grid, t0 + n·dt: dt's representation and the product round, γ_2 relative
    assert summary["t_end"] == pytest.approx(2.0, rel=gamma(2))
    assert set(summary["final_joint_angles_deg"]) == {"root", "h1", "h2", "h3", "h4", "h5", "h6"}
    for f in ("results.h5", "outputs.csv", "plots/hinge_angles.png", "plots/cable_forces.png",
              "plots/marker_panel6_centre.png"):
        assert (out / f).stat().st_size > 0
    # the deformed bodies for ParaView and the animation (frames every 5 s: the one at t = 0 in 2 s)
    assert summary["fields"]["frames"] == 1
    assert (out / "fields.xdmf").stat().st_size > 0 and (out / "fields.h5").stat().st_size > 0
    assert len(list(out.glob("animation.*"))) == 1
    assert len(list((out / "cache").glob("*.h5"))) == 2          # one yoke, one panel file shared by six panels
    assert not [p for p in out.rglob(".nomo-tmp*")]
