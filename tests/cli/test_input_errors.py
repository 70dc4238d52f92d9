"""Bad input fails before any work with a message naming the input, the value and the fix."""
from __future__ import annotations

import os

import pytest

from tests.conftest import run_nomo, run_python


@pytest.fixture(scope="module")
def bar_msh(tmp_path_factory):
    path = tmp_path_factory.mktemp("err") / "bar.msh"
    run_nomo(["mesh", "bar", "--order", "1", "-o", path])
    return path


def _fails(args, *needles, ranks=1):
    proc = run_nomo(args, ranks=ranks, check=False, timeout=120)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    for needle in needles:
        assert needle in proc.stderr, f"{needle!r} not in:\n{proc.stderr}"
    return proc


def test_missing_mesh_file(tmp_path):
    _fails(["modes", tmp_path / "nope.msh"], "nope.msh", "does not exist", "nomo mesh")


def test_unknown_fix_surface_lists_the_surfaces(bar_msh):
    _fails(["modes", bar_msh, "--fix", "end9"], "--fix end9", "end0, end1")


@pytest.mark.parametrize("spec, needle", [
    ("E=nan,nu=0.3,rho=7850", "not a finite number"),
    ("E=-1,nu=0.3,rho=7850", "must be positive"),
    ("E=1e9,nu=0.5,rho=7850", "(-1, 0.5)"),
    ("E=1e9,nu=0.3", "missing rho"),
    ("unobtainium", "not in the library"),
])
def test_bad_material(bar_msh, spec, needle):
    _fails(["modes", bar_msh, "--material", spec], needle)


def test_bad_degree_and_count(bar_msh):
    _fails(["modes", bar_msh, "--degree", "3"], "--degree 3", "1 or 2")
    _fails(["modes", bar_msh, "--n", "0"], "--n 0")


def test_unknown_builder_and_parameter(tmp_path):
    _fails(["mesh", "barr", "-o", tmp_path / "x.msh"], "unknown mesh 'barr'", "bar, plate")
    _fails(["mesh", "bar", "--set", "lenght=2", "-o", tmp_path / "x.msh"], "lenght", "length (default")
    _fails(["mesh", "bar", "-o", tmp_path / "x.txt"], "x.txt", ".msh")
    assert not os.listdir(tmp_path), "a failed run left files behind"


def test_bad_mesh_option(tmp_path):
    _fails(["mesh", "bar", "--order", "3", "-o", tmp_path / "x.msh"], "order", "1 or 2")
    _fails(["mesh", "bar", "--size", "-1", "-o", tmp_path / "x.msh"], "size", "positive")


@pytest.mark.mpi
def test_errors_raise_on_every_rank(tmp_path):
    """A mesh error found by gmsh on rank 0 reaches every rank (no rank hangs in a collective)."""
    missing = tmp_path / "missing.msh"
    code = f"""
from mpi4py import MPI
from core.errors import MeshError
from reference.body_mesh import read_msh
try:
    read_msh({str(missing)!r}, MPI.COMM_WORLD)
except MeshError as exc:
    print(f"rank {{MPI.COMM_WORLD.rank}} raised: {{exc}}", flush=True)
"""
    proc = run_python(code, ranks=2, timeout=120)
    assert "rank 0 raised" in proc.stdout and "rank 1 raised" in proc.stdout, proc.stdout
    _fails(["modes", missing], "does not exist", ranks=2)
