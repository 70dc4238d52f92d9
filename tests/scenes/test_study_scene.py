"""Scene studies (scenes/study): a scene's runs against a reference that converges over refinement levels.

Two rigid rods (2 kg, 1 m, I = m L²/3 about the hinge at one end) on their own hinges, driven by
constant torques τ₁ = 0.5 and τ₂ = 0.6 N·m (no gravity) and latched at 90°. Closed forms (as in
tests/scenes/test_simulate.py): φ_i = τ_i t²/(2I) until the latch, so the latch times are
t_i = √(2 I (π/2) / τ_i) and the hinge spread φ₂ − φ₁ = (τ₂ − τ₁) t²/(2I). Generalised-α integrates
a constant acceleration exactly and events are located to 1e-9 s, so latch times are met to about
1.1e-9 s (tests/scenes/test_simulate.py), at any step; the step only changes the latch's spring
transient afterwards.
* the reference: levels dt = 0.01 s and 0.005 s, tolerance 0.05: the second level changes the outputs
  by the latched rods' transient (k = 100 N·m/rad on I = 2/3 kg m², ωh ≤ 0.12: a few 1e-3), so it is
  the reference and the study records the change;
* "stronger spring 1" (τ₁' = 0.55, a `set` override): hinge 1 latches a fraction √(τ₁/τ₁') − 1 =
  −4.65 % early, hinge 2 as before; until rod 2 latches the spread is half the reference's, so its
  history error is at least ½ (τ₂ − τ₁)/τ₂ · 90° / max s_ref. (Equal torques would latch both hinges
  at the same instant, which the integrator records as one event: hinge 2 never latches there.);
* "coarse" (dt = 0.02 s): the latch times to the event tolerance again.
"""
from __future__ import annotations

import math

import pytest
from mpi4py import MPI

from core.errors import InputError
from scenes.study.run import run_study
from scenes.study.schema import load_study
from tests.tolerances import SAFETY

MASS, L = 2.0, 1.0
I_HINGE = MASS * L ** 2 / 3
TAU1, TAU2 = 0.5, 0.6
LATCH_TOL = SAFETY * 1.1e-9      # s: the event location and the Newton tolerance at the latch speed


def _rod(name, z):
    return f"""
[bodies.{name}]
kind = "rigid"
mass = {MASS}
com = [{L / 2}, 0.0, {z}]
inertia = [1e-3, {MASS * L ** 2 / 12}, {MASS * L ** 2 / 12}]
markers = {{hinge = [0.0, 0.0, {z}], tip = [{L}, 0.0, {z}]}}
"""


def _hinge(k, z, tau):
    return f"""
[[joints]]
name = "h{k}"
type = "revolute"
body1 = "ground"
body2 = "rod{k}"
marker2 = "hinge"
axis = [0.0, 0.0, 1.0]
[[forces]]
name = "spring{k}"
type = "constant_torque"
joint = "h{k}"
torque = {tau}
[[forces]]
name = "lock{k}"
type = "latch"
joint = "h{k}"
angle_deg = 90.0
stiffness = 100.0
damping = 1.0
"""


SCENE = """
[scene]
title = "two rods"
t_end = 2.5
effects = []
[output]
dt = 0.01
[solver]
dt = 0.01
tol = 1e-10
""" + _rod("rod1", 0.0) + _rod("rod2", 0.5) + _hinge(1, 0.0, TAU1) + _hinge(2, 0.5, TAU2)

STUDY = """
title = "two rods latching"
[reference]
scene = "rods.toml"
levels = [{dt = 0.01}, {dt = 0.005}]
tolerance = 0.05
[outputs]
markers = ["rod1.tip"]
latch_times = true
hinge_spread = true
[variants."stronger spring 1"]
kind = "scene"
set = {"forces.spring1.torque" = 0.55}
[variants.coarse]
kind = "scene"
dt = 0.02
"""


def _files(folder, study=STUDY):
    (folder / "rods.toml").write_text(SCENE)
    (folder / "study.toml").write_text(study)
    return str(folder / "study.toml")


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scene-study")
    out = folder / "out"
    return folder, out, run_study(load_study(_files(folder)), str(out), comm=MPI.COMM_WORLD)


def _variant(summary, name):
    return next(v for v in summary["variants"] if v["name"] == name)


def test_the_reference_converges_and_says_so(studied):
    _, _, summary = studied
    conv = summary["reference"]["convergence"]
    assert conv["converged"] and conv["reference_level"] == 2
    assert [lv["dt"] for lv in conv["levels"]] == [0.01, 0.005]
    assert 0.0 < conv["levels"][1]["change"] < 0.05
    t = summary["reference"]["cases"]["scene"]["latch_times"]
    for k, tau in ((1, TAU1), (2, TAU2)):
        assert abs(t[f"h{k}"] - math.sqrt(2 * I_HINGE * (math.pi / 2) / tau)) <= LATCH_TOL, (k, t)
    # the spread peaks when rod 2 latches: (τ₂ − τ₁) t₂²/(2I) = (τ₂ − τ₁)/τ₂ · 90°, the latch spring's
    # overshoot of rod 2 afterwards can only add to it (bounded by 2x here: the latch is damped)
    s_max = summary["reference"]["cases"]["scene"]["hinge_spread_max_deg"]
    assert (TAU2 - TAU1) / TAU2 * 90.0 * (1 - 1e-6) <= s_max < 2 * (TAU2 - TAU1) / TAU2 * 90.0


def test_the_errors_are_the_closed_form_ones(studied):
    _, _, summary = studied
    assert summary["failed"] == []
    st = _variant(summary, "stronger spring 1")["errors"]["scene"]
    # each latch time within LATCH_TOL of its closed form, over t₁ ≈ 2 s: 2·LATCH_TOL/2 s on the fraction
    assert abs(st["latch_times"]["h1"]["fraction"] - (math.sqrt(TAU1 / 0.55) - 1)) <= 2 * LATCH_TOL / 2.0
    assert abs(st["latch_times"]["h2"]["delta_s"]) <= 2 * LATCH_TOL
    s_max = summary["reference"]["cases"]["scene"]["hinge_spread_max_deg"]
    assert 0.5 * (TAU2 - TAU1) / TAU2 * 90.0 / s_max * (1 - 1e-6) <= st["hinge_spread"] <= 1.0
    assert _variant(summary, "stronger spring 1")["error"] >= st["hinge_spread"]
    coarse = _variant(summary, "coarse")["errors"]["scene"]
    assert all(abs(x["delta_s"]) <= 2 * LATCH_TOL for x in coarse["latch_times"].values())
    assert _variant(summary, "coarse")["cost"]["dt"] == 0.02


def test_the_reports(studied):
    _, out, summary = studied
    for name in ("table.md", "table.csv", "pareto.png", "summary.json", "history_scene_rod1.tip.png"):
        assert (out / name).is_file(), name
    table = (out / "table.md").read_text()
    assert "| reference level 2 (the reference) |" in table and "| stronger spring 1 |" in table
    assert "Reference: level 2 of 2, converged" in table
    assert sorted(p.name for p in (out / "variants").iterdir()) == [
        "coarse.json", "reference_level_1.json", "reference_level_2.json", "stronger_spring_1.json"]


def test_a_rerun_takes_every_run_from_its_file(studied):
    folder, out, _ = studied
    summary = run_study(load_study(str(folder / "study.toml")), str(out), comm=MPI.COMM_WORLD)
    assert all(v["from_earlier_run"] for v in summary["variants"])


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("levels = [{dt = 0.01}, {dt = 0.005}]", "levels = [{dt = 0.01}]"), "at least two runs"),
    (lambda s: s.replace("tolerance = 0.05\n", ""), "needs tolerance"),
    (lambda s: s.replace('markers = ["rod1.tip"]', 'markers = ["rod3.tip"]'), "'rod3.tip', which scene"),
    (lambda s: s.replace('kind = "scene"\nset', 'kind = "modal"\nset'), "kind = \"scene\""),
    (lambda s: s.replace("{dt = 0.005}", '{dt = 0.005, variant = "nope"}'), "nope"),
    (lambda s: s.replace('"forces.spring1.torque"', '"forces.spring9.torque"'), "spring9"),
    (lambda s: s.replace("latch_times = true", 'latch_times = true\nmarker_motion = "elastic"'), "marker_motion"),
])
def test_bad_scene_study_files_are_named_before_any_work(tmp_path, edit, message):
    path = _files(tmp_path, study=edit(STUDY))
    with pytest.raises(InputError, match=message):
        load_study(path)


@pytest.mark.mpi
def test_a_scene_study_in_parallel_gives_the_serial_table_and_reports_a_failing_group(studied, tmp_path):
    """`mpirun -n 2 nomo study --parallel variants` on the scene study: the reference's levels on both ranks,
    "stronger spring 1" on group 0 (rank 0) and "coarse" on group 1 (rank 1), where it fails: its results
    folder is taken by a file, which the scene run finds only when it starts. The failure is recorded with
    its error, the other group's variant and the reports are still written, the job ends (exit 1: a
    variant failed) instead of waiting for rank 1.

    Bound: both jobs run each variant on one process with the same steps; the latch times of either are
    within LATCH_TOL of the closed form (test_the_errors_are_the_closed_form_ones), so within 2·LATCH_TOL
    of each other, and a latch moved by Δt moves the histories by at most the largest rate times Δt: the
    hinges turn at most at τ t₁/I ≈ 1.6 rad/s (the latch springs only return that energy), the tip at
    L times that, against peaks of at least 15° (the spread) and L (the tip), so every error measure
    moves by at most 2 rad/s · 2·LATCH_TOL / 15°, relative to (1 + error).
    """
    import json

    from tests.conftest import run_nomo

    _, _, serial = studied
    path = _files(tmp_path)
    two = tmp_path / "two"
    (two / "runs").mkdir(parents=True)
    (two / "runs" / "coarse").write_text("not a folder")
    proc = run_nomo(["study", path, "-o", two, "--parallel", "variants", "--json"], ranks=2, check=False,
                    timeout=120)
    assert proc.returncode == 1, proc.stderr[-2000:]
    parallel = json.loads(proc.stdout)
    assert parallel["ranks"] == 2 and parallel["parallel_variants"] == 2 and parallel["failed"] == ["coarse"]
    failed = _variant(parallel, "coarse")
    assert failed["status"] == "failed" and "runs/coarse' is a file" in failed["error_message"], failed
    bound = 2.0 * 2 * LATCH_TOL / math.radians(15.0)
    a, b = _variant(serial, "stronger spring 1"), _variant(parallel, "stronger spring 1")
    assert b["status"] == "ok" and abs(a["error"] - b["error"]) <= bound * (1 + a["error"]), (a["error"], b["error"])
    for k in ("h1", "h2"):
        for s in (serial, parallel):
            assert s["reference"]["cases"]["scene"]["latch_times"][k] is not None
        ta = serial["reference"]["cases"]["scene"]["latch_times"][k]
        assert abs(ta - parallel["reference"]["cases"]["scene"]["latch_times"][k]) <= 2 * LATCH_TOL
    for name in ("table.md", "summary.json", "variants/stronger_spring_1.json", "variants/coarse.json"):
        assert (two / name).is_file(), name


CRASH = """
import os, sys, time
from mpi4py import MPI
import scenes.study.run as R
from scenes.study.schema import load_study

real = R._scene_study_run

def crashing(study, v, out_dir, comm, say):
    if v.name == "coarse":       # group 1 (rank 1) dies without a word once group 0's variant is on disk
        done = R.variant_path(out_dir, "stronger spring 1")
        deadline = time.monotonic() + 60
        while not os.path.exists(done) and time.monotonic() < deadline:
            time.sleep(0.05)
        os._exit(3)
    return real(study, v, out_dir, comm, say)

R._scene_study_run = crashing
R.run_study(load_study(sys.argv[1]), sys.argv[2], comm=MPI.COMM_WORLD, parallel_variants=True)
"""


@pytest.mark.slow          # ~20 s on this 2-core machine; `make test-mpi` (-m mpi) runs it
@pytest.mark.mpi
def test_a_rank_that_dies_in_one_group_ends_the_job_and_a_rerun_computes_only_its_variant(tmp_path):
    """`--parallel variants` on 2 ranks, the process of group 1 killing itself (os._exit, no MPI_Finalize) in
    its scene variant after group 0 has written its own: mpirun ends the whole job with that exit status
    and names the rank, nobody waits; the finished variants are whole files, and a rerun takes them from
    there and computes only the one that died."""
    import json
    import subprocess
    import sys

    from tests.conftest import ROOT, _env, mpirun_prefix

    path = _files(tmp_path)
    out = tmp_path / "out"
    script = tmp_path / "crash.py"
    script.write_text(CRASH)
    proc = subprocess.run(mpirun_prefix(2) + [sys.executable, str(script), path, str(out)], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=180)      # a hang: TimeoutExpired
    assert proc.returncode == 3, (proc.returncode, proc.stderr[-2000:])
    assert "Exit code:    3" in proc.stdout + proc.stderr
    names = sorted(p.name for p in (out / "variants").iterdir())
    assert names == ["reference_level_1.json", "reference_level_2.json", "stronger_spring_1.json"]
    for p in (out / "variants").iterdir():
        assert json.loads(p.read_text())["status"] == "ok"
    summary = run_study(load_study(path), str(out), comm=MPI.COMM_WORLD)
    assert summary["failed"] == []
    assert {v["name"]: v["from_earlier_run"] for v in summary["variants"]} == {"stronger spring 1": True,
                                                                            "coarse": False}
