"""`nomo study`: a reference and variants side by side (scenes/study), on a bar whose answers are known.

The bar (0.4 x 0.08 x 0.05 m steel, Q2 hexahedra) is held at its root interface (all six components
of the patch's rigid fit) and loaded at its tip by a general force and moment. Independent
references:
* variant A re-runs the reference's own analysis: its error is exactly zero (the same computation);
* the modal variant "static modes" keeps the inertia-relief static modes of the root's and the
  tip's unit loads: the nodal solution K u = p_tip + B_root μ lies exactly in the span of those
  modes and the rigid motions (the load p_tip + B_root μ is self-equilibrated, so inertia relief
  leaves it unchanged, and it is a combination of the two interfaces' unit loads), so its error is
  round-off;
* the modal variant "8 em" (free-free eigenmodes only) misses the local root and tip deformation:
  its error is large, and the table shows that.
"""
from __future__ import annotations

import json
import os

import pytest
from mpi4py import MPI

from core.errors import InputError
from scenes.study.run import run_study, variant_path
from scenes.study.schema import load_study
from tests.bar_inputs import BAR, BAR_MESH
from tests.conftest import run_nomo
from tests.reference.conditioning import bar_kappa
from tests.tolerances import SAFETY, solve_bound

MESH = BAR_MESH
CASE = MESH + """
[[supports]]
interface = "root"
kind = "interface"
[[loads]]
interface = "tip"
force = [30.0, 100.0, -50.0]
moment = [2.0, 0.0, 1.0]
[analysis]
type = "linear_static"
"""
BODY = 'title = "study bar"\n' + MESH + "[modes]\neigen = 8\n"
STUDY = """
title = "bar: a tip load, the root held"
[reference]
cases = ["tipload.toml"]
[outputs]
points = ["tip"]
[variants.A]
kind = "nodal"
analysis = "linear_static"
[variants."static modes"]
kind = "modal"
body = "body.toml"
modes = { eigen = 0, frm = ["root", "tip"], omega0 = 0.0 }
[variants."8 em"]
kind = "modal"
body = "body.toml"
"""


def _files(folder, study=STUDY, case=CASE):
    (folder / "tipload.toml").write_text(case)
    (folder / "body.toml").write_text(BODY)
    (folder / "study.toml").write_text(study)
    return str(folder / "study.toml")


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    out = folder / "out"
    summary = run_study(load_study(_files(folder)), str(out), comm=MPI.COMM_WORLD)
    return folder, out, summary


def _variant(summary, name):
    return next(v for v in summary["variants"] if v["name"] == name)


@pytest.mark.roundoff
def test_the_errors_are_the_known_ones(studied):
    _, _, summary = studied
    assert summary["failed"] == []
    a = _variant(summary, "A")
    assert a["error"] == 0.0 and all(x == 0.0 for x in a["errors"]["tipload.toml"]["tip"]["signed_percent"])
    # Static modes: the exact span, so only the solves' round-off is left: the nodal reference and the
    # static modes each come from a solve with the bar's κ (closed form), SAFETY for the projections.
    kappa = bar_kappa(E=210e9, nu=0.3, **BAR)
    assert _variant(summary, "static modes")["error"] <= 2 * SAFETY * solve_bound(kappa)
    # Eigenmodes alone: a truncation error of tens of per cent (seen 32 %): a modelling quantity, bounded
    # below so that the table cannot report a truncated set as exact.
    assert _variant(summary, "8 em")["error"] > 0.05
    assert "static modes" in summary["pareto_front"] and "A" in summary["pareto_front"]
    assert _variant(summary, "static modes")["cost"]["n_modes"] == 12
    assert _variant(summary, "8 em")["a_priori"]["n_modes"] == 8


def test_the_reports_are_written(studied):
    _, out, summary = studied
    for name in ("table.md", "table.csv", "pareto.png", "summary.json"):
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text())["pareto_front"] == summary["pareto_front"]
    table = (out / "table.md").read_text()
    assert "| tipload.toml | tip | 8 em |" in table and "reference" in table
    assert not [n for n in os.listdir(out) if n.startswith(".nomo-tmp")]


def test_a_rerun_computes_only_what_is_missing(studied):
    folder, out, _ = studied
    os.remove(variant_path(str(out), "8 em"))               # as if the run had been killed during "8 em"
    summary = run_study(load_study(str(folder / "study.toml")), str(out), comm=MPI.COMM_WORLD)
    again = {v["name"]: v["from_earlier_run"] for v in summary["variants"]}
    assert again == {"A": True, "static modes": True, "8 em": False}
    # The reduction of "8 em" is cached by its inputs' hash: not recomputed either.
    assert _variant(summary, "8 em")["cost"]["reduced_in_this_run"] is False


def test_a_changed_case_reruns_everything(studied, tmp_path):
    folder, out, _ = studied
    _files(tmp_path, case=CASE.replace("[30.0, 100.0, -50.0]", "[0.0, 100.0, 0.0]"))
    summary = run_study(load_study(str(tmp_path / "study.toml")), str(out), comm=MPI.COMM_WORLD)
    assert not any(v["from_earlier_run"] for v in summary["variants"])


def test_the_command_line(studied, tmp_path):
    folder, _, _ = studied
    proc = run_nomo(["study", folder / "study.toml", "-o", tmp_path / "cli", "--only", "A", "--quiet"])
    assert "Pareto front: A" in proc.stdout
    assert sorted(os.listdir(tmp_path / "cli" / "variants")) == ["A.json", "reference.json"]


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace('cases = ["tipload.toml"]', 'cases = ["nothere.toml"]'), "nothere.toml"),
    (lambda s: s.replace('points = ["tip"]', 'points = ["p20"]'), "'p20', which case 'tipload.toml' does not define"),
    (lambda s: s.replace('analysis = "linear_static"', 'analysis = "buckling"'), "must be one of linear_static"),
    (lambda s: s.replace('kind = "nodal"', 'kind = "nodel"'), "kind = 'nodel'"),
    (lambda s: s + "\n[extra]\nx = 1\n", "unknown key 'extra'"),
    (lambda s: s.replace('body = "body.toml"\nmodes', 'body = "body.toml"\nmode = 1\nmodes'), "unknown key 'mode'"),
    (lambda s: s.replace("modes = { eigen = 0,", "modes = { eigen = -1,"), "modes.eigen = -1"),
])
def test_bad_study_files_are_named_before_any_work(tmp_path, edit, message):
    path = _files(tmp_path, study=edit(STUDY))
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace("[", r"\[")):
        load_study(path)


def test_a_dirichlet_case_is_refused_for_modal_variants(tmp_path):
    path = _files(tmp_path, case=CASE.replace('kind = "interface"', 'kind = "dirichlet"'))
    with pytest.raises(InputError, match='kind = "interface" in the case'):
        load_study(path)


def test_a_killed_study_keeps_what_finished(tmp_path):
    """SIGKILL while the study runs; the rerun takes every finished variant from its file, computes the rest."""
    import signal
    import subprocess
    import sys
    import time

    from tests.conftest import ROOT, _env

    path = _files(tmp_path)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cli", "study", path, "-o", str(out), "--quiet"], cwd=ROOT,
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = out / "variants" / "A.json"
    deadline = time.monotonic() + 300
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert first.exists(), "the study ended or timed out before its first variant finished"
    finished = {p.name for p in (out / "variants").iterdir() if p.suffix == ".json"}
    for p in (out / "variants").iterdir():                 # written atomically: every file is whole JSON
        json.loads(p.read_text())
    summary = run_study(load_study(path), str(out), comm=MPI.COMM_WORLD)
    reused = {v["name"]: v["from_earlier_run"] for v in summary["variants"]}
    names = {"A": "A.json", "static modes": "static_modes.json", "8 em": "8_em.json"}
    assert reused == {n: f in finished for n, f in names.items()}
    assert summary["failed"] == [] and not [n for n in os.listdir(out) if n.startswith(".nomo-tmp")]


@pytest.mark.mpi
@pytest.mark.roundoff
def test_variants_in_parallel_give_the_serial_table(tmp_path):
    """`mpirun -n 2 nomo study --parallel variants`: two groups of one rank run the variants side by side,
    the reference runs on both ranks; the table is the serial one to round-off."""
    from tests.conftest import run_nomo_json

    path = _files(tmp_path)
    serial = run_nomo_json(["study", path, "-o", tmp_path / "one"])
    parallel = run_nomo_json(["study", path, "-o", tmp_path / "two", "--parallel", "variants"], ranks=2)
    assert parallel["ranks"] == 2 and parallel["parallel_variants"] == 2 and parallel["failed"] == []
    # The reference on 2 ranks against 1: the same solve in another summation order, each within
    # solve_bound(κ) of the exact one (κ of the bar in closed form); every variant's error moves by at most that.
    kappa = bar_kappa(E=210e9, nu=0.3, **BAR)
    bound = 2 * solve_bound(kappa)
    for a, b in zip(serial["variants"], parallel["variants"]):
        assert a["name"] == b["name"] and a["status"] == b["status"] == "ok"
        assert abs(a["error"] - b["error"]) <= bound * (1 + a["error"]), (a["name"], a["error"], b["error"])
    ref1 = serial["reference"]["cases"]["tipload.toml"]["motions"]["tip"]
    ref2 = parallel["reference"]["cases"]["tipload.toml"]["motions"]["tip"]
    for sl in (slice(0, 3), slice(3, 6)):
        scale = max(abs(x) for x in ref1[sl])
        assert max(abs(x - y) for x, y in zip(ref1[sl], ref2[sl])) <= bound * scale


def test_the_batch_steps_give_the_whole_table(studied, tmp_path):
    """A batch job's steps (mpi_runs/study_slurm.sh): --reference-only, one --only per variant, --collect."""
    folder, _, summary = studied
    study = str(folder / "study.toml")
    out = tmp_path / "batch"
    missing = run_nomo(["study", study, "-o", out, "--collect", "--quiet"], check=False)
    assert missing.returncode == 2 and "--reference-only" in missing.stderr
    names = run_nomo(["study", study, "--list"]).stdout.splitlines()
    assert names == ["A", "static modes", "8 em"]
    run_nomo(["study", study, "-o", out, "--reference-only", "--quiet"])
    partial = run_nomo(["study", study, "-o", out, "--collect", "--quiet"], check=False)
    assert partial.returncode == 1 and "missing" in partial.stdout
    for name in names:
        run_nomo(["study", study, "-o", out, "--only", name, "--quiet"])
    collected = json.loads(run_nomo(["study", study, "-o", out, "--collect", "--json"]).stdout)
    assert collected["failed"] == [] and {"A", "static modes"} <= set(collected["pareto_front"])
    # The same computations in other processes (whose BLAS may run another number of threads, another
    # summation order): each error within the reference solve's round-off, as in the parallel test.
    kappa = bar_kappa(E=210e9, nu=0.3, **BAR)
    for a, b in zip(summary["variants"], collected["variants"]):
        assert a["name"] == b["name"] and b["from_earlier_run"]
        assert abs(a["error"] - b["error"]) <= 2 * solve_bound(kappa) * (1 + a["error"])


def test_the_slurm_script_submits_the_three_steps(studied, tmp_path):
    """mpi_runs/study_slurm.sh against a stand-in `sbatch` that runs each job at once, in submission order
    (the order the dependencies impose), array tasks one after the other; the table is the whole one."""
    import stat
    import subprocess

    from tests.conftest import ROOT, _env

    folder, _, summary = studied
    fake = tmp_path / "bin" / "sbatch"
    fake.parent.mkdir()
    fake.write_text("""#!/usr/bin/env bash
wrap=; array=
for a in "$@"; do case $a in --wrap=*) wrap=${a#--wrap=};; --array=*) array=${a#--array=};; esac; done
echo "$@" >> "$(dirname "$0")/calls"
id=$(( $(wc -l < "$(dirname "$0")/calls") ))
if [ -n "$array" ]; then
  for i in $(seq ${array%-*} ${array#*-}); do SLURM_ARRAY_TASK_ID=$i bash -c "$wrap" >/dev/null 2>&1 || exit 1; done
else
  bash -c "$wrap" >/dev/null 2>&1 || exit 1
fi
echo $id
""")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    # `nomo` as this interpreter runs it (a venv's script, or none at all in a bare Debian root).
    nomo = tmp_path / "bin" / "nomo"
    nomo.write_text(f"#!/bin/sh\nexec {__import__('sys').executable} -m cli \"$@\"\n")
    nomo.chmod(nomo.stat().st_mode | stat.S_IEXEC)
    env = _env()
    env["PATH"] = f"{fake.parent}{os.pathsep}{env['PATH']}"
    env["NOMO"] = str(nomo)
    out = tmp_path / "slurm-run"
    proc = subprocess.run(["bash", os.path.join(ROOT, "mpi_runs", "study_slurm.sh"), str(folder / "study.toml"),
                           str(out), "1"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "variants 2 (3 tasks)" in proc.stdout
    calls = (fake.parent / "calls").read_text().splitlines()
    assert len(calls) == 3 and "--dependency=afterok:1" in calls[1] and "--dependency=afterany:2" in calls[2]
    collected = json.loads((out / "summary.json").read_text())
    assert collected["failed"] == [] and [v["name"] for v in collected["variants"]] == ["A", "static modes", "8 em"]
    # The front orders by time, which is noise between the two modal variants (both microseconds); A (exact)
    # and "static modes" (exact span, far faster than A) are on it whatever the timings.
    assert {"A", "static modes"} <= set(collected["pareto_front"])
