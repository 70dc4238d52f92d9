"""Shared test helpers: run the `nomo` command serially or under `mpirun -n 2`."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# A process that imported mpi4py is an MPI singleton, and its environment (and that of every process it
# starts, e.g. pytest-xdist's workers) carries the singleton's PMIX_* and OMPI_* job variables. A child
# `mpirun` that inherits them takes itself for part of that job and exits 1 without a word. So children
# get none of them; a user's own MCA settings (OMPI_MCA_* other than the job's ess/orte/pmix) stay.
def _job_variable(name: str) -> bool:
    if name.startswith(("PMIX_", "PRTE_MCA_ess", "OMPI_COMM_WORLD", "OMPI_UNIVERSE", "OMPI_APP_CTX", "OMPI_FIRST")):
        return True
    return name.startswith("OMPI_MCA_") and name[9:].startswith(("ess", "orte_", "pmix"))


def _env():
    env = {k: v for k, v in os.environ.items() if not _job_variable(k)}
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    # OpenMPI refuses root without these; OpenMPI 5 warns about tcp on one machine.
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    env.setdefault("PRTE_MCA_rmaps_default_mapping_policy", ":oversubscribe")
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def mpirun_prefix(n: int) -> list[str]:
    mpirun = shutil.which("mpirun") or shutil.which("mpiexec")
    if mpirun is None:
        pytest.fail("mpirun not found: install mpi-default-bin (make setup does)")
    return [mpirun, "--allow-run-as-root", "--oversubscribe", "-n", str(n)]


def run_nomo(args, ranks: int = 1, cwd=None, check: bool = True, timeout: float = 600):
    """Run `python -m cli ARGS` (under mpirun when ranks > 1); returns CompletedProcess."""
    cmd = [sys.executable, "-m", "cli", *map(str, args)]
    if ranks > 1:
        cmd = mpirun_prefix(ranks) + cmd
    proc = subprocess.run(cmd, cwd=cwd or ROOT, env=_env(), capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(
            f"nomo {' '.join(map(str, args))} (ranks={ranks}) exited {proc.returncode}\n"
            f"stdout:\n{proc.stdout[-4000:]}\nstderr:\n{proc.stderr[-4000:]}"
        )
    return proc


def run_nomo_json(args, ranks: int = 1, cwd=None):
    proc = run_nomo([*args, "--json"], ranks=ranks, cwd=cwd)
    return json.loads(proc.stdout)


def run_python(code: str, ranks: int = 1, timeout: float = 600):
    """Run a Python snippet (under mpirun when ranks > 1); returns CompletedProcess, raising on failure."""
    cmd = [sys.executable, "-c", code]
    if ranks > 1:
        cmd = mpirun_prefix(ranks) + cmd
    proc = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise AssertionError(f"python snippet (ranks={ranks}) exited {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


# ---------------------------------------------------------------- one-line summary
# `make test` ends with one line: passed, failed, skipped (grouped by reason), deselected, wall time.
# It is printed at unconfigure, after pytest's own summary, so it is the run's last line (xdist workers
# stay silent; the controller prints it).
_SUMMARY: dict = {}


def _skip_reason(report) -> str:
    longrepr = report.longrepr
    reason = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    reason = reason.removeprefix("Skipped: ").strip()
    for cut in ("; ", ": ", " ("):          # the reason's first clause: the fix follows in pytest's -ra list
        reason = reason.split(cut, 1)[0]
    return reason[:60]


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if hasattr(config, "workerinput"):
        return
    import time

    stats = terminalreporter.stats
    counts = {k: len([r for r in stats.get(k, []) if getattr(r, "when", "call") in ("call", "setup", "teardown")])
              for k in ("passed", "failed", "error", "skipped", "xfailed", "xpassed")}
    counts["deselected"] = len(stats.get("deselected", []))
    reasons: dict[str, int] = {}
    for r in stats.get("skipped", []):
        key = _skip_reason(r)
        reasons[key] = reasons.get(key, 0) + 1
    start = getattr(terminalreporter, "_sessionstarttime", None)
    _SUMMARY.update(counts=counts, reasons=reasons, exitstatus=int(exitstatus),
                    wall=(time.time() - start) if start else None, markexpr=config.getoption("markexpr", ""))


def pytest_unconfigure(config):
    if hasattr(config, "workerinput") or not _SUMMARY or config.getoption("collectonly", False):
        return
    c, reasons = _SUMMARY["counts"], _SUMMARY["reasons"]
    parts = [f"{c['passed']} passed"]
    parts += [f"{c[k]} {k}" for k in ("failed", "error", "xfailed", "xpassed") if c[k]]
    if c["skipped"]:
        why = "; ".join(f"{n}× {reason}" for reason, n in sorted(reasons.items(), key=lambda kv: -kv[1]))
        parts.append(f"{c['skipped']} skipped ({why})")
    else:
        parts.append("0 skipped")
    if c["deselected"]:
        parts.append(f"{c['deselected']} deselected (-m {_SUMMARY['markexpr']!r})" if _SUMMARY["markexpr"]
                     else f"{c['deselected']} deselected")
    wall = _SUMMARY["wall"]
    verdict = "PASSED" if _SUMMARY["exitstatus"] == 0 else f"FAILED (pytest exit {_SUMMARY['exitstatus']})"
    line = f"nomo tests {verdict}: " + ", ".join(parts) + (f" in {wall:.1f} s ({wall / 60:.1f} min)" if wall is not None else "")
    print(line, flush=True)
