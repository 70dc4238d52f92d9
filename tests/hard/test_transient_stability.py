"""Hard case 9: nonlinear transients that generalised-α destabilises, and the history of a failed run.

Difficulty: a spinning beam (1 m steel bar, 20 × 20 mm, its root clamp spun up about x to
Ω = 6 rad/s over 15 s and then held at Ω; St. Venant–Kirchhoff, generalised-α ρ∞ = 0.9,
Δt = 0.02 s, full Newton) develops a step-to-step oscillation in the steady spin and Newton fails
at t = 19.22 s, while ρ∞ = 0.5 runs through. The failed run wrote no result file: the whole
history was lost with it. Stable behaviour (reference/analyses/transient/): the oscillation is
detected early — a NumericalWarning naming ρ∞ and Δt and the fix (lower rho_inf or dt) seconds
before the failure; the failure's error names the scheme too; and the history up to the last
converged step is written, marked incomplete (summary complete = false, t_last).

Reference for the histories: the rigid rotation of the tip about the spun clamp, from which
the elastic beam deviates by at most twice the static deflection under the angular
acceleration (module docstring of test_spinning_beam).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from reference.results import read_results
from tests.conftest import run_nomo

BAR = """
[mesh]
builder = "bar"
params = {{ length = {length}, width = 0.02, height = {height} }}
size = 0.02
hex = true
order = 1
[element]
degree = 1
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
"""


def test_failed_transient_writes_its_history_marked_incomplete(tmp_path):
    """A tip load that jumps 20× at t = 2.4 ms beyond what 3 Newton iterations take: step 5 fails.

    The error names the step, the scheme and Δt; the result file holds steps 0–4, marked incomplete,
    equal to a complete run to t = 2 ms (the same operations on the same steps: round-off only).
    """
    load = """
[[supports]]
interface = "root"
kind = "dirichlet"
[[loads]]
interface = "tip"
force = [0.0, 2000.0, 0.0]
time = "t/0.005 + 20*min(max((t-0.0024)*1e6, 0), 1)"
[analysis]
type = "transient"
dt = 5e-4
nonlinear = true
"""
    case = tmp_path / "jump.toml"
    case.write_text('title = "jump"\n' + BAR.format(length=0.5, height=0.03) + load + "t_end = 0.01\nmax_iterations = 3\n")
    out = tmp_path / "jump.h5"
    proc = run_nomo(["reference", case, "-o", out], check=False)
    assert proc.returncode == 1, proc.stderr
    assert "transient step 5/20 (t = 0.0025 s) did not converge" in proc.stderr
    assert "Newmark γ = 0.5, β = 0.25" in proc.stderr and "Δt = 0.0005 s" in proc.stderr
    assert "marked incomplete" in proc.stderr and str(out) in proc.stderr and "Traceback" not in proc.stderr
    part = read_results(str(out))
    assert part["summary"]["complete"] is False and part["summary"]["t_last"] == pytest.approx(0.002, rel=1e-12)
    assert "did not converge" in part["summary"]["failure"]
    assert np.allclose(part["steps"]["time"], 5e-4 * np.arange(5), rtol=0, atol=1e-15)
    ref_case = tmp_path / "ref.toml"
    ref_case.write_text('title = "ref"\n' + BAR.format(length=0.5, height=0.03) + load + "t_end = 0.002\n")
    run_nomo(["reference", ref_case, "-o", tmp_path / "ref.h5"])
    ref = read_results(str(tmp_path / "ref.h5"))
    assert ref["summary"]["complete"] is True
    u_part, u_ref = part["interfaces"]["tip"]["u"], ref["interfaces"]["tip"]["u"]
    assert u_part.shape == u_ref.shape == (5, 3)
    # Steps 1-4 converge within 3 iterations in both runs; the runs differ only in the failed step's
    # retries, so each step is the same Newton solve, converged to ‖R‖ ≤ 1e-8 of the step's force scale.
    # The step matrix (c_M M + c_K K at Δt = 0.5 ms) is mass-dominated and well conditioned on this
    # mesh, so 1e-6 of the largest displacement is a wide bound; a lost or shifted step is off by 50 %.
    diff = np.abs(u_part - u_ref).max()
    assert diff <= 1e-6 * np.abs(u_ref).max(), diff
    assert np.abs(u_ref[-1]).max() > 0


SPIN = """
[[prescribed]]
interface = "root"
axis = [1.0, 0.0, 0.0]
angle = "6*15*(min(t/15,1)**2/2 + (cos(2*pi*min(t/15,1)) - 1)/(4*pi*pi)) + 6*max(t-15, 0)"
[analysis]
type = "transient"
method = "generalized-alpha"
rho_inf = {rho}
dt = 0.02
t_end = 21.0
nonlinear = true
newton = "full"
"""
L, W, H = 1.0, 0.02, 0.02


def spin_angle(t):
    tau = min(t / 15, 1.0)
    return 6 * 15 * (tau**2 / 2 + (math.cos(2 * math.pi * tau) - 1) / (4 * math.pi**2)) + 6 * max(t - 15, 0.0)


def _rigid_tip(t):
    """Displacement (m) of the tip centroid (W/2, H/2, L) when the root centroid (W/2, H/2, 0) turns by θ about x."""
    th = spin_angle(t)
    y, z = 0.0, L                      # the tip relative to the root centroid
    return np.array([0.0, y * math.cos(th) - z * math.sin(th) - y, y * math.sin(th) + z * math.cos(th) - z])


@pytest.mark.slow
def test_spinning_beam(tmp_path):
    """ρ∞ = 0.9: warned seconds before Newton fails, history written; ρ∞ = 0.5: runs through, no warning.

    Deviation from the rigid rotation during spin-up: the angular acceleration θ̈ ≤ 2Ω/T = 0.8 rad/s²
    bends the arm as a linearly varying load ρAθ̈z, tip deflection 11ρAθ̈L⁴/(120EI) = 8.2e-5 m
    (20 × 20 mm, EI = 2800 N m²); at most twice that with dynamics, so 2e-4 m.
    """
    runs = {}
    for rho in (0.9, 0.5):
        case = tmp_path / f"spin{rho}.toml"
        case.write_text('title = "spin"\n' + BAR.format(length=L, height=H) + SPIN.format(rho=rho))
        out = tmp_path / f"spin{rho}.h5"
        proc = run_nomo(["reference", case, "-o", out], check=False, timeout=1200)
        runs[rho] = (proc, read_results(str(out)))
    proc, bad = runs[0.9]
    assert proc.returncode == 1 and "did not converge" in proc.stderr
    assert "ρ∞ = 0.9, Δt = 0.02 s" in proc.stderr and "rho_inf=0.5" in proc.stderr
    s = bad["summary"]
    assert s["complete"] is False
    seen = s["oscillation"]["first_seen_t"]
    # Early: the warning comes at least a second (50 steps) before the failing step, after the spin-up.
    assert seen is not None and 15.0 < seen < s["t_last"] - 1.0, (seen, s["t_last"])
    assert any("ρ∞ = 0.9" in w and "period 2Δt" in w for w in s["warnings"])
    good_proc, good = runs[0.5]
    assert good_proc.returncode == 0, good_proc.stderr
    assert good["summary"]["complete"] is True and good["summary"]["oscillation"]["first_seen_t"] is None
    for res in (bad, good):
        times, u = res["steps"]["time"], res["interfaces"]["tip"]["u"]
        for k in range(0, len(times), 50):
            if times[k] <= 15.0:
                assert np.linalg.norm(u[k] - _rigid_tip(times[k])) < 2e-4, (times[k], u[k], _rigid_tip(times[k]))
