"""Shared test helpers: run the `nomo` command serially or under `mpirun -n 2`."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _env():
    env = dict(os.environ)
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
    """Run `python -m scenes.cli ARGS` (under mpirun when ranks > 1); returns CompletedProcess."""
    cmd = [sys.executable, "-m", "scenes.cli", *map(str, args)]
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
