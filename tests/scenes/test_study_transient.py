"""Transient studies (scenes/study): histories at points, the reference a nonlinear nodal transient.

The bar of tests/bar_inputs.py (0.4 m steel, root held in all six components of the patch's rigid
fit) under a tip force 100·sin(2π·20 t) N in y, 10 steps of 1 ms. The reference is the
geometrically nonlinear nodal transient ([reference] set analysis.nonlinear = true); the variants:
* "linear": the linear nodal transient. The tip moves δ ≈ F L³/(3 E I) = 1.2e-5 m statically
  (I = 0.08·0.05³/12 m⁴), δ/L = 3e-5: the geometric nonlinearity of a transverse tip load is of
  second order in δ/L (axial shortening, membrane stiffening), so the two histories agree far below
  10·δ/L = 3e-4, the bound asserted (a wrong sign, a missing step or an unmatched window is 1e0);
* "modal": the scene bar.toml (the bar as a flexible body, a fixed joint at its root, the same
  force) simulated with 4 eigenmodes + the static modes of the root's and the tip's unit loads. Its
  error is what the two models and their schemes give at ωh ~ 1.6 for the 260 Hz first bending
  mode; the test checks the study's measure of it against the histories recomputed here from the
  scene's own results.h5 (a second reading of the same runs), to round-off.
The measure itself is checked against closed forms in test_history_errors_closed_form.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from scenes.study.report import a_priori_tracking, history_errors
from scenes.study.run import run_study
from scenes.study.schema import load_study
from tests.bar_inputs import BAR, BAR_MESH

CASE = BAR_MESH + """
[[supports]]
interface = "root"
kind = "interface"
[[loads]]
interface = "tip"
force = [0.0, 100.0, 0.0]
time = "sin(2*pi*20*t)"
[analysis]
type = "transient"
[analysis.transient]
dt = 0.001
t_end = 0.01
field_every = 5
"""
BODY = 'title = "study bar"\n' + BAR_MESH + '[modes]\neigen = 4\nfrm = ["root", "tip"]\nomega0 = 0.0\n'
SCENE = """
[scene]
title = "bar, tip load"
t_end = 0.01
effects = ["flexibility"]
[output]
dt = 0.001
[bodies.bar]
kind = "flexible"
body = "body.toml"
[[joints]]
name = "root"
type = "fixed"
body1 = "ground"
body2 = "bar"
marker2 = "root"
[[forces]]
name = "tipload"
type = "point_force"
body = "bar"
marker = "tip"
force = [0.0, 100.0, 0.0]
time = {type = "sine", frequency_hz = 20.0}
"""
STUDY = """
title = "bar: a sine tip load, the root held"
[reference]
cases = ["tipload.toml"]
set = { "analysis.nonlinear" = true }
[outputs]
points = ["tip"]
[target]
speedup = 100.0
[variants.linear]
kind = "nodal"
analysis = "transient"
[variants.modal]
kind = "modal"
scene = "bar.toml"
paper_error_percent = 11.0
"""


def _files(folder, study=STUDY):
    (folder / "tipload.toml").write_text(CASE)
    (folder / "body.toml").write_text(BODY)
    (folder / "bar.toml").write_text(SCENE)
    (folder / "study.toml").write_text(study)
    return str(folder / "study.toml")


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    folder = tmp_path_factory.mktemp("transient-study")
    out = folder / "out"
    summary = run_study(load_study(_files(folder)), str(out), comm=MPI.COMM_WORLD)
    return folder, out, summary


def _variant(summary, name):
    return next(v for v in summary["variants"] if v["name"] == name)


def test_history_errors_closed_form():
    """r = sin ωt on a grid through its peaks; v = (1 + ε) r: every measure is ε (peak error +ε); v = sin(ωt + φ):
    max |v − r| = 2 sin(φ/2) at the zeros of cos(ωt + φ/2) (on the grid), the peak error 0; a variant on a
    coarser grid that samples a linear history is interpolated exactly."""
    t = np.linspace(0.0, 1.0, 401)                 # ωt = 2πt: peaks and the deviation's maxima on the grid
    r = np.column_stack([np.sin(2 * np.pi * t)] * 3 + [0.5 * np.sin(2 * np.pi * t)] * 2 + [np.zeros_like(t)])
    eps = 0.03
    e = history_errors(t, (1 + eps) * r, t, r)
    # round-off: each quantity is a few operations on numbers of order 1: 1e-14 is ~100 ε_machine
    assert all(abs(x - 100 * eps) < 1e-12 for x in e["history_percent"][:5]) and e["history_percent"][5] is None
    assert all(abs(x - 100 * eps) < 1e-12 for x in e["peak_percent"][:5]) and e["peak_percent"][5] is None
    assert abs(e["translation"] - eps) < 1e-14 and abs(e["rotation"] - eps) < 1e-14
    phi = 2 * np.pi * 0.05                         # a shift of 20 grid steps: the extrema stay on the grid
    v = np.column_stack([np.sin(2 * np.pi * t + phi)] * 6)
    e = history_errors(t, v, t, r[:, [0] * 6])
    assert all(abs(x - 100 * 2 * np.sin(phi / 2)) < 1e-11 for x in e["history_percent"])
    assert all(abs(x) < 1e-11 for x in e["peak_percent"])
    lin = np.column_stack([t] * 6)
    e = history_errors(t[::8], lin[::8], t, lin)   # linear interpolation of a linear history: exact
    assert max(e["history_percent"]) < 1e-12
    with pytest.raises(ValueError, match="covers"):
        history_errors(t[:200], lin[:200], t, lin)


def test_spearman_tracking_closed_form():
    """Errors that fall as the largest frequency rises and rise with the static completeness error: ρ = ∓1."""
    modal = [{"error": err, "a_priori": {"f_max_hz": f, "static_completeness": c, "n_modes": 10}}
             for err, f, c in ((0.3, 100.0, 0.2), (0.1, 300.0, 0.05), (0.2, 200.0, 0.1), (0.05, 400.0, 0.01))]
    tr = a_priori_tracking(modal)
    assert tr["rho"]["f_max_hz"] == pytest.approx(-1.0) and tr["rho"]["static_completeness"] == pytest.approx(1.0)
    assert tr["rho"]["n_modes"] is None and tr["best"] in ("f_max_hz", "static_completeness")


def test_the_nonlinear_reference_and_the_linear_variant(studied):
    _, _, summary = studied
    assert summary["failed"] == [] and summary["kind"] == "transient"
    lin = _variant(summary, "linear")
    assert lin["error"] < 3e-4, lin["errors"]                 # 10·δ/L (module docstring)
    ref = summary["reference"]["cost"]
    assert ref["newton_iterations"] >= 10 and "newton_iterations" not in lin["cost"]
    assert ref["n_dofs"] == lin["cost"]["n_dofs"] == 4455
    assert ref["peak_mib"] > 0 and lin["cost"]["peak_mib"] > 0
    # the static solution that the a-priori completeness is measured against: δ = F L³/(3EI) to the
    # shear and end effects of a 0.4 x 0.05 bar (Timoshenko: (h/L)² ~ 2 %), 10 % asserted
    dy = summary["reference"]["cases"]["tipload.toml"]["static"]["tip"][1]
    assert dy == pytest.approx(100.0 * 0.4**3 / (3 * 210e9 * 0.08 * 0.05**3 / 12), rel=0.1)


def test_the_modal_history_error_is_the_one_recomputed_from_the_scene_results(studied):
    import h5py

    _, out, summary = studied
    modal = _variant(summary, "modal")
    ref = json.loads((out / "variants" / "reference.json").read_text())["cases"]["tipload.toml"]
    with h5py.File(out / "runs" / "modal" / "results.h5") as f:
        ts = f["t"][()]
        sim = np.column_stack([f[f"outputs/bar.tip.{q}"][()] for q in ("x", "y", "z", "rx", "ry", "rz")])
    tr, r = np.asarray(ref["times"]), np.asarray(ref["histories"]["tip"])
    assert ts[-1] == pytest.approx(tr[-1], abs=1e-9) and len(ts) == len(tr)      # the reference's window and step
    dev = np.linalg.norm(sim[:, :3] - r[:, :3], axis=1).max() / np.linalg.norm(r[:, :3], axis=1).max()
    # the same numbers read twice (JSON keeps 17 digits): equal to the round-off of the norms
    assert modal["errors"]["tipload.toml"]["tip"]["translation"] == pytest.approx(dev, rel=1e-12)
    hy = 100 * np.abs(sim[:, 1] - r[:, 1]).max() / np.abs(r[:, 1]).max()
    assert modal["errors"]["tipload.toml"]["tip"]["history_percent"][1] == pytest.approx(hy, rel=1e-12)
    # the driven component moves: a history that stayed at zero would be 100 % off
    assert 0.0 < modal["errors"]["tipload.toml"]["tip"]["history_percent"][1] < 100.0
    assert modal["cost"]["n_modes"] == 16 and modal["a_priori"]["static_completeness"] >= 0.0
    assert modal["cost"]["steps"] == 10 and modal["speedup"] > 0


def test_the_reports_and_the_verdict(studied):
    from scenes.study.report import closing_lines

    _, out, summary = studied
    for name in ("table.md", "table.csv", "pareto.png", "summary.json", "history_tipload_tip.png"):
        assert (out / name).is_file(), name
    # the nodal runs' field snapshots stay in the results folder, not beside the case file
    folder = out.parent
    assert (out / "runs" / "reference" / "tipload_fields.xdmf").is_file()
    assert not [n for n in os.listdir(folder) if "_fields" in n]
    table = (out / "table.md").read_text()
    assert "| tipload.toml | tip | modal | max|Δ|/peak % |" in table and "| tipload.toml | tip | modal | peak % |" in table
    best = summary["best_modal"]
    assert best["variant"] == "modal" and best["target_speedup"] == 100.0
    assert best["speedup"] == pytest.approx(summary["reference"]["cost"]["per_run_s"] / best["per_run_s"])
    assert best["speedup_met"] == (best["speedup"] >= 100.0)
    assert best["paper_error_percent"] == 11.0 and best["error_met"] == (100 * best["error"] <= 11.0)
    assert any(line.startswith("Best modal variant: modal") for line in closing_lines(summary))


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace('analysis = "transient"', 'analysis = "linear_static"'), "must be one of transient"),
    (lambda s: s.replace('scene = "bar.toml"', 'scene = "nothere.toml"'), "nothere.toml' does not exist"),
    (lambda s: s.replace('scene = "bar.toml"', 'body = "body.toml"'), "unknown key 'body'"),
    (lambda s: s.replace('points = ["tip"]', 'points = ["tip"]\nt_end = 1.0'), "after the case's t_end"),
    (lambda s: s.replace('[target]\nspeedup = 100.0', '[target]\nspeedup = -1'), "speedup = -1"),
    (lambda s: s.replace('[variants.modal]', '[variants.modal]\ndt = -0.002'), "dt = -0.002"),
])
def test_bad_transient_study_files_are_named_before_any_work(tmp_path, edit, message):
    path = _files(tmp_path, study=edit(STUDY))
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace("[", r"\[")):
        load_study(path)


def test_a_study_mixing_static_and_transient_cases_is_refused(tmp_path):
    # without [reference] set: analysis.nonlinear on a linear_static case is an error of its own (linear_static
    # takes no options), which would be reported first
    path = _files(tmp_path, study=STUDY.replace('cases = ["tipload.toml"]', 'cases = ["tipload.toml", "static.toml"]')
                  .replace('set = { "analysis.nonlinear" = true }\n', ''))
    (tmp_path / "static.toml").write_text(CASE.split("[analysis]")[0] + '[analysis]\ntype = "linear_static"\n')
    with pytest.raises(InputError, match="mixes transient"):
        load_study(path)
    assert os.path.isfile(path)


@pytest.mark.slow          # ~35 s on this 2-core machine; `make test-mpi` (-m mpi) runs it
@pytest.mark.mpi
@pytest.mark.roundoff
def test_scene_variants_in_parallel_give_the_serial_table(studied, tmp_path):
    """`mpirun -n 2 nomo study --parallel variants` on the study whose modal variant simulates a scene: the
    reference on both ranks, "linear" on group 0 and "modal" (its reduction and its scene) on group 1 alone.
    The job ends (it used to write every result and then wait in MPI finalisation: slepc4py's exit hook,
    collective on COMM_WORLD, entered by the group that had imported SLEPc only) with the serial table.

    Bound: the reference on 2 ranks against 1 is the same nonlinear transient summed in another order.
    Each of its 10 steps solves with K + M/(βΔt²), whose condition number is at most max(κ(K), κ(M))
    (a ratio of sums of positive terms), i.e. the bar's closed-form κ(K); the Newmark recursion does not
    amplify a state's error, so after 10 steps the histories differ by at most 10 · 2 · solve_bound(κ) of
    their peak (2: either run's error). The variants run on one rank in both jobs, and every error
    measure, a deviation relative to the reference's peak, moves by at most that bound (1 + error).
    """
    from tests.conftest import run_nomo
    from tests.reference.conditioning import bar_kappa
    from tests.tolerances import solve_bound

    _, one, serial = studied
    path = _files(tmp_path)
    two = tmp_path / "two"
    # a hang shows as subprocess.TimeoutExpired: the serial study takes ~20 s on this 2-core machine
    proc = run_nomo(["study", path, "-o", two, "--parallel", "variants", "--json"], ranks=2, timeout=300)
    parallel = json.loads(proc.stdout)
    assert parallel["ranks"] == 2 and parallel["parallel_variants"] == 2 and parallel["failed"] == []
    bound = 10 * 2 * solve_bound(bar_kappa(E=210e9, nu=0.3, **BAR))
    for a, b in zip(serial["variants"], parallel["variants"]):
        assert a["name"] == b["name"] and a["status"] == b["status"] == "ok"
        assert abs(a["error"] - b["error"]) <= bound * (1 + a["error"]), (a["name"], a["error"], b["error"])
    assert _variant(parallel, "modal")["cost"]["reduced_in_this_run"]          # group 1 reduced the body itself
    for name in ("reference", "linear", "modal"):
        h1 = np.asarray(json.loads((one / "variants" / f"{name}.json").read_text())["cases"]["tipload.toml"]
                        ["histories"]["tip"])
        h2 = np.asarray(json.loads((two / "variants" / f"{name}.json").read_text())["cases"]["tipload.toml"]
                        ["histories"]["tip"])
        assert h1.shape == h2.shape == (11, 6), name
        for sl in (slice(0, 3), slice(3, 6)):          # translations and rotations, each against its own peak
            assert np.abs(h1[:, sl] - h2[:, sl]).max() <= bound * np.abs(h1[:, sl]).max(), (name, sl)
    assert (two / "runs" / "modal" / "results.h5").is_file() and (two / "table.md").is_file()
