"""Case 15, faults: a full disk, signals mid-run, unwritable places, an untrustworthy cache, two runs on one cache.

The stable behaviour in every case: one clear line (no traceback, no PETSc signal 11 or MPI_ABORT), no
file left that a rerun would trust or that nothing cleans, the places checked before the long work,
cache entries verified by the content hash they carry, and one reduction for two concurrent runs.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, _env, run_nomo
from tests.hard.conftest import litter
from tests.hard.inputs import BAR_CASE, BAR_MESH, ROD, write_bar, write_case, write_scene

pytestmark = pytest.mark.hard

CRASH_SIGNS = ("Traceback", "Signal 11", "signal 11", "MPI_ABORT", "Segmentation")


def clean_failure(proc, code: int, *phrases) -> None:
    """``proc`` exited ``code`` with one message holding ``phrases`` and none of the signs of a crash."""
    assert proc.returncode == code, (proc.returncode, proc.stderr[-3000:])
    for sign in CRASH_SIGNS:
        assert sign not in proc.stderr, proc.stderr[-3000:]
    for phrase in phrases:
        assert phrase in proc.stderr, proc.stderr[-3000:]


def nomo_env(args, env_changes: dict, drop=()):
    env = _env()
    env.update(env_changes)
    for k in drop:
        env.pop(k, None)
    return subprocess.run([sys.executable, "-m", "cli", *map(str, args)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)


# ------------------------------------------------------------------------------------------- a full disk
@pytest.mark.parametrize("command, ranks", [
    ("reduce", 1), pytest.param("reduce", 2, marks=[pytest.mark.mpi, pytest.mark.slow]), ("reference", 1)])
def test_full_disk_during_reduce_and_reference(tmp_path, full_folder, command, ranks):
    """`nomo reduce -o FULL/body.h5` (or `nomo reference`) on a disk with 4 kB free: before, PETSc signal 11
    and MPI_ABORT (exit 59) from closing the half-written HDF5 file, and a temporary left. Now: exit 1, one
    line naming the file, the space and the fix, and nothing left on the disk."""
    name = "body.h5" if command == "reduce" else "case.h5"
    src = write_bar(tmp_path) if command == "reduce" else write_case(tmp_path)
    proc = run_nomo([command, src, "-o", full_folder / name, "--quiet"], ranks=ranks, check=False)
    clean_failure(proc, 1, f"writing {full_folder / name}: no space left on the device",
                  "free space there or write to another folder")
    assert sorted(os.listdir(full_folder)) == ["filler"], "no destination and no temporary may be left"


def test_full_disk_during_the_cache_write_of_simulate(tmp_path, full_folder):
    """The cache on a full disk: the reduction ran, its modal data cannot be written. Exit 1 with the message,
    no temporary in the cache, no results published (the simulation never ran on data that is not there)."""
    scene = write_scene(tmp_path)
    cache = full_folder / "cache"
    proc = run_nomo(["simulate", scene, "-o", tmp_path / "out", "--cache", cache, "--quiet", "--no-plots"],
                    check=False)
    clean_failure(proc, 1, "no space left on the device", str(cache))
    assert litter(full_folder) == [] and not [n for n in os.listdir(cache) if n.endswith(".h5")]
    assert not (tmp_path / "out" / "results.h5").exists()


# ------------------------------------------------------------------------------------------- signals
def _interrupt(cmd_args, wait_for: str, sig, delay: float = 0.0):
    """Start `nomo CMD_ARGS`, send ``sig`` once a progress line contains ``wait_for``; (returncode, stderr)."""
    # SIGINT as a terminal delivers it: a run started in the background of a shell (CI, `make test &`)
    # inherits SIGINT ignored, and Python then keeps ignoring it
    proc = subprocess.Popen([sys.executable, "-m", "cli", *map(str, cmd_args)], cwd=ROOT, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if wait_for in line:
            time.sleep(delay)
            proc.send_signal(sig)
            break
    rest = proc.stderr.read()
    proc.communicate(timeout=120)
    return proc.returncode, "".join(seen) + rest, rest


BIG_BAR = 'title = "bar to interrupt"\n' + BAR_MESH.replace("size = 0.025", "size = 0.01") + """
[modes]
eigen = 10
"""


@pytest.mark.parametrize("wait_for, sig, code", [
    ("mesh and interfaces", signal.SIGINT, 130),      # inside gmsh, which sets SIGINT to SIG_DFL when imported
    pytest.param("assembled K and M", signal.SIGINT, 130, marks=pytest.mark.slow),
    pytest.param("eigenmodes:", signal.SIGTERM, 143, marks=pytest.mark.slow),
])
def test_signals_during_reduce(tmp_path, wait_for, sig, code):
    """Ctrl-C during `nomo reduce` printed a 25-line traceback (and killed the process outright while gmsh
    meshed). Now: status 128 + signal, one line, no output file and no temporary."""
    body = write_bar(tmp_path, BIG_BAR)
    out = tmp_path / "out"
    out.mkdir()
    rc, err, after = _interrupt(["reduce", body, "-o", out / "bar.h5"], wait_for, sig)
    assert rc == code, err[-3000:]
    assert after.strip().splitlines() == [f"nomo reduce: interrupted by {signal.Signals(sig).name}; no output of "
                                          "the unfinished step was kept (temporary files removed)"], after
    assert os.listdir(out) == []


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signals_during_integration(tmp_path, sig, code):
    """Ctrl-C while a scene integrates exited with no word. Now: one line, status 130 (SIGTERM 143), no
    `.nomo-tmp-*` left in the results folder."""
    scene = tmp_path / "rod.toml"
    scene.write_text(ROD)
    out = tmp_path / "out"
    rc, err, after = _interrupt(["simulate", scene, "-o", out, "--no-plots"], "system:", sig, delay=0.5)
    assert rc == code, err[-3000:]
    assert after.strip().splitlines()[-1].startswith(f"nomo simulate: interrupted by {signal.Signals(sig).name}")
    assert "Traceback" not in err
    assert litter(tmp_path) == []


HOLD = """
import sys, time
from core.files import atomic_file, staged_files
from mpi4py import MPI
kind, dest = sys.argv[1], sys.argv[2]
if kind == "file":
    with atomic_file(dest, prefix=".nomo-modal-", suffix=".h5") as tmp:
        open(tmp, "wb").write(b"half a modal data file")
        print("holding", flush=True)
        time.sleep(120)
else:
    with staged_files([dest], MPI.COMM_SELF) as (tmp,):
        open(tmp, "wb").write(b"half a results file")
        print("holding", flush=True)
        time.sleep(120)
"""


def _holder(kind: str, dest):
    proc = subprocess.Popen([sys.executable, "-c", HOLD, kind, str(dest)], cwd=ROOT, env=_env(),
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "holding"
    return proc


def test_sigkill_mid_write_leaves_nothing_that_nothing_cleans(tmp_path):
    """SIGKILL cannot be caught: a killed modal data write left `.nomo-modal-*.h5`, a killed simulate left
    `OUT/.nomo-tmp-*/results.h5`, and nothing removed them. Now temporaries carry their owner's host and pid,
    and the next write into the folder removes those of dead owners (a live run's are left alone)."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    cache.mkdir()
    out.mkdir()
    killed = [_holder("file", cache / "a.h5"), _holder("stage", out / "results.h5")]
    alive = _holder("file", cache / "b.h5")
    try:
        for p in killed:
            p.send_signal(signal.SIGKILL)
            p.wait()
        assert len(litter(cache)) == 2 and len(litter(out)) == 1      # cache: the killed write's and the live one's
        # the next write into each folder: a reduction into the cache, a simulation into the results folder
        body = write_bar(tmp_path)
        run_nomo(["reduce", body, "-o", cache / "bar.h5", "--quiet"])
        scene = tmp_path / "rod.toml"
        scene.write_text(ROD.replace("t_end = 100.0", "t_end = 0.01"))
        run_nomo(["simulate", scene, "-o", out, "--no-plots", "--quiet"])
        remaining = litter(cache)
        assert len(remaining) == 1 and f".{alive.pid}~" in remaining[0], remaining   # the live holder's only
        assert litter(out) == [] and (out / "results.h5").exists() and (cache / "bar.h5").exists()
    finally:
        alive.kill()
        alive.wait()


# ------------------------------------------------------------------------------------------- unwritable places
@pytest.mark.parametrize("command", ["reduce", "simulate"])
def test_unwritable_home_names_home_and_the_cache_variable(tmp_path, readonly_folder, command):
    """With HOME unwritable, every FE command died with a PermissionError traceback from the FFCx JIT cache.
    Now: exit 2 before the work, naming the JIT cache folder, HOME, XDG_CACHE_HOME and the fix."""
    body = write_bar(tmp_path)
    args = (["reduce", body, "-o", tmp_path / "bar.h5"] if command == "reduce" else
            ["simulate", write_scene(tmp_path), "-o", tmp_path / "out", "--cache", tmp_path / "cache"])
    proc = nomo_env(args, {"HOME": str(readonly_folder)}, drop=("XDG_CACHE_HOME",))
    clean_failure(proc, 2, "DOLFINx JIT cache folder", f"HOME={readonly_folder}", "set XDG_CACHE_HOME (or HOME)")
    assert "assembled" not in proc.stderr and "reducing" not in proc.stderr and not (tmp_path / "bar.h5").exists()


def _commands(tmp_path, ro):
    body = write_bar(tmp_path)
    case = write_case(tmp_path)
    scene = write_scene(tmp_path)
    msh = tmp_path / "bar.msh"
    return {
        "mesh": ["mesh", "bar", "--size", "0.05", "-o", ro / "bar.msh"],
        "modes": ["modes", msh, "-o", ro / "bar-modes.xdmf"],
        "reference": ["reference", case, "-o", ro / "case.h5"],
        "reduce": ["reduce", body, "-o", ro / "bar.h5"],
        "simulate -o": ["simulate", scene, "-o", ro / "out", "--cache", tmp_path / "cache"],
        "simulate --cache": ["simulate", scene, "-o", tmp_path / "out", "--cache", ro / "cache"],
    }


@pytest.mark.parametrize("command", ["mesh", "modes", "reference", "reduce", "simulate -o", "simulate --cache"])
def test_output_into_a_readonly_folder_is_refused_before_the_work(tmp_path, readonly_folder, command):
    """`-o` into a read-only folder gave tracebacks (mesh, modes, reference) or failed only after the whole
    computation (reduce: 46 s; simulate: the whole run). Now: exit 2 with the folder named, before any
    meshing, assembly or reduction."""
    args = _commands(tmp_path, readonly_folder)
    if command == "modes":
        run_nomo(["mesh", "bar", "--size", "0.05", "--hex", "--order", "1", "-o", tmp_path / "bar.msh"])
    proc = run_nomo(args[command], check=False)
    clean_failure(proc, 2)
    assert "not writable" in proc.stderr or "cannot create folder" in proc.stderr, proc.stderr
    assert str(readonly_folder) in proc.stderr
    for work in ("meshing", "assembl", "reducing", "solving"):
        assert work not in proc.stderr, proc.stderr


@pytest.mark.parametrize("command", ["simulate", "plan"])
def test_a_cache_that_is_a_file_is_refused_before_the_work(tmp_path, command):
    """`--cache README.md` failed with FileExistsError after the reduction ran. Now: exit 2 at once."""
    scene = write_scene(tmp_path)
    args = [command, scene, "--cache", os.path.join(ROOT, "README.md")]
    if command == "simulate":
        args += ["-o", tmp_path / "out"]
    proc = run_nomo(args, check=False)
    clean_failure(proc, 2, "README.md' is a file, not a folder", "--cache DIR")
    assert "reducing" not in proc.stderr


# ------------------------------------------------------------------------------------------- the cache
@pytest.fixture(scope="module")
def cached_scene(tmp_path_factory):
    """A one-bar scene run once: (scene path, cache folder, the plan's modal data entry, the summary)."""
    from mpi4py import MPI

    from scenes.run import run_scene

    tmp = tmp_path_factory.mktemp("cache")
    scene = write_scene(tmp)
    run = run_scene(scene, str(tmp / "out"), comm=MPI.COMM_WORLD, cache=str(tmp / "cache"), plots=False)
    return scene, str(tmp / "cache"), run.plan.bodies[0].modal_data, run.summary


def _replace_entry(entry_path: str, how: str, tmp_path) -> None:
    if how == "truncated":
        size = os.path.getsize(entry_path)
        os.truncate(entry_path, size // 2)
    elif how == "corrupt":
        with open(entry_path, "r+b") as fh:
            fh.seek(0)
            fh.write(b"\xff" * 4096)          # the superblock and the root group's header
    elif how == "foreign":
        from reduction.modal_data import write_modal_data
        from tests.multibody.bodies import plate_data

        # another body's modal data put under this entry's name (by hand, or by a cache shared with care)
        write_modal_data(entry_path, plate_data(), cache_key="0123456789abcdef")


@pytest.mark.parametrize("how", ["truncated", "corrupt", "foreign"])
def test_an_untrustworthy_cache_entry_is_reported_and_recomputed(tmp_path, cached_scene, how, capsys):
    """The cache was trusted by file name: modal data of another mesh placed under the scene's hash was used
    silently, `nomo plan` reported a truncated entry as "cache: hit", a corrupt entry blocked `nomo simulate`.
    Now each entry carries the content hash of its inputs: `nomo plan` reports such an entry as bad, and a run
    recomputes it with a warning and gives the same answer as the run that wrote the good entry."""
    from mpi4py import MPI

    from cli.main import main
    from scenes.plan import cache_entry_state
    from scenes.run import run_scene

    scene, cache, entry, summary = cached_scene
    assert cache_entry_state(entry.path, entry.hash)[0] == "hit"
    _replace_entry(entry.path, how, tmp_path)
    state, why = cache_entry_state(entry.path, entry.hash)
    assert state == "bad", why
    assert main(["plan", scene, "--cache", cache]) == 0
    out = capsys.readouterr().out
    assert "cache: bad" in out and "cache: hit" not in out and "to compute: 1 modal data file(s)" in out
    with pytest.warns(UserWarning, match=r"cache entry .* recomputing it"):
        run = run_scene(scene, str(tmp_path / "out"), comm=MPI.COMM_WORLD, cache=cache, plots=False)
    assert cache_entry_state(entry.path, entry.hash)[0] == "hit"
    # one process, the same inputs: the recomputed reduction and run repeat the first bit for bit
    assert run.summary["final_joint_angles_deg"] == summary["final_joint_angles_deg"]


def test_two_concurrent_runs_compute_a_reduction_once(tmp_path):
    """Two `nomo simulate` on one fresh cache both computed every reduction (correct, twice the work). Now a
    lock per entry: the second run waits for the first's file and uses it; both give the same results."""
    scene = write_scene(tmp_path)
    cache = tmp_path / "cache"
    procs = [subprocess.Popen([sys.executable, "-m", "cli", "simulate", scene, "-o", tmp_path / f"out{k}",
                               "--cache", cache, "--no-plots"], cwd=ROOT, env=_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for k in (1, 2)]
    results = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, results):
        assert p.returncode == 0, err[-3000:]
    reductions = sum(err.count("is not cached: reducing") for _, err in results)
    assert reductions == 1, [err for _, err in results]
    a, b = (json.loads((tmp_path / f"out{k}" / "summary.json").read_text()) for k in (1, 2))
    assert a["final_joint_angles_deg"] == b["final_joint_angles_deg"]


STUDY = """
title = "bar: a tip load"
[reference]
cases = ["case.toml"]
[outputs]
points = ["tip"]
[variants."4 em"]
kind = "modal"
body = "bar.toml"
"""


def test_a_study_recomputes_an_untrustworthy_cache_entry(tmp_path):
    """A study's modal data cache was trusted by file name too: a truncated entry (a study killed while it
    copied its cache, a disk that filled up) blocked the rerun. Now the entry carries its content hash and
    the rerun reduces it again with a warning, giving the same tip motion."""
    from mpi4py import MPI

    from scenes.study.run import run_study, variant_path
    from scenes.study.schema import load_study

    write_bar(tmp_path)
    write_case(tmp_path, BAR_CASE.replace('kind = "dirichlet"', 'kind = "interface"'))
    (tmp_path / "study.toml").write_text(STUDY)
    out = tmp_path / "out"
    first = run_study(load_study(str(tmp_path / "study.toml")), str(out), comm=MPI.COMM_WORLD)
    (entry,) = (out / "cache").glob("*.h5")
    os.truncate(entry, os.path.getsize(entry) // 2)
    os.remove(variant_path(str(out), "4 em"))
    lines = []
    again = run_study(load_study(str(tmp_path / "study.toml")), str(out), comm=MPI.COMM_WORLD, progress=lines.append)
    (v1,), (v2,) = first["variants"], again["variants"]
    assert v2["cost"]["reduced_in_this_run"] is True
    assert any("truncated or corrupt" in line and "recomputing it" in line for line in lines), lines
    # one process, the same inputs: the recomputed reduction repeats the first bit for bit
    assert v2["errors"] == v1["errors"] and v2["error"] == v1["error"]
