"""Case 17, input limits: mode counts the DOFs or memory cannot take, mesh sizes that give degenerate or
unbounded meshes, wrong TOML types and unknown keys: rejected before the work, naming the key, the value and
the fix (once, on rank 0, under MPI)."""
from __future__ import annotations

import pytest

from core.errors import InputError
from core.input_checks import mode_count
from tests.conftest import run_nomo
from tests.hard.inputs import BAR_BODY, BAR_CASE, BAR_DOFS, write_bar, write_case

pytestmark = pytest.mark.hard


@pytest.fixture(scope="module")
def bar_msh(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "bar.msh"
    run_nomo(["mesh", "bar", "--set", "length=0.4", "--set", "width=0.08", "--set", "height=0.05", "--size", "0.05",
              "--hex", "--order", "1", "-o", path])
    return path


def test_more_modes_than_the_dofs_allow(bar_msh):
    """`nomo modes bar.msh --n 1000` on a 765-DOF mesh said "did not converge … raise max_it or check the
    supports" (wrong cause, wrong fix). Now: exit 2 naming --n, the DOFs and the most modes they allow, before
    the eigensolver runs. The limit: a Krylov–Schur basis of max(2n, n + 15) vectors must fit in the DOFs."""
    proc = run_nomo(["modes", bar_msh, "--n", "1000", "--no-shapes"], check=False)
    assert proc.returncode == 2, proc.stderr
    most = min(BAR_DOFS // 2, BAR_DOFS - 15)
    assert f"--n = 1006: the body has {BAR_DOFS} DOFs, enough for at most {most} modes" in proc.stderr
    assert "lower --n" in proc.stderr and "did not converge" not in proc.stderr and "iteration" not in proc.stderr
    # the bound itself: the largest count is accepted, one more is not
    mode_count("--n", most, BAR_DOFS, "lower --n")
    with pytest.raises(InputError, match="enough for at most"):
        mode_count("--n", most + 1, BAR_DOFS, "lower --n")


def test_a_body_file_asking_for_100000_eigenmodes(tmp_path):
    """`eigen = 100000` on a 17k-DOF panel ran for minutes toward a 14 GB Krylov basis. Now: exit 2 before K
    and M are assembled, naming the key, the DOFs and the fix."""
    body = write_bar(tmp_path, BAR_BODY.replace("eigen = 4", "eigen = 100000"))
    proc = run_nomo(["reduce", body, "-o", tmp_path / "bar.h5"], check=False)
    assert proc.returncode == 2, proc.stderr
    assert f"[modes] eigen = 100006: the body has {BAR_DOFS} DOFs" in proc.stderr
    assert "--set modes.eigen=N" in proc.stderr and "assembled K and M" not in proc.stderr


def test_a_basis_larger_than_the_memory_is_refused():
    """The memory bound: 8 bytes per entry of max(2n, n + 15) vectors of n_dofs entries, against half of the
    available memory (os.sysconf). A billion DOFs and 1000 modes need 16 TB: refused with the size."""
    with pytest.raises(InputError, match=r"--n = 1000: the eigensolver's basis of 2000 vectors × 1000000000 DOFs "
                                         r"needs 1.6e\+04 GB"):
        mode_count("--n", 1000, 10**9, "lower --n")
    mode_count("--n", 10, 10**4, "lower --n")      # 20 vectors × 10⁴ DOFs: 1.6 MB, accepted


def test_mesh_sizes_that_give_unbounded_meshes():
    """`--size 1e-5` ran unbounded. Now: exit 2 with the estimated cell count, 6 V / h³ tetrahedra for the
    default bar (1 x 0.05 x 0.05 m: 6 × 2.5e-3 / 1e-15 = 1.5e13), and a size to give instead."""
    proc = run_nomo(["mesh", "bar", "--size", "1e-5", "-o", "/tmp/never-written.msh"], check=False)
    assert proc.returncode == 2, proc.stderr
    assert "mesh option `size` = 1e-05 m: about 1.5e+13 cells (0.0025 m³ / size³)" in proc.stderr
    assert "give a larger size" in proc.stderr


@pytest.mark.parametrize("edit, match", [
    (("size = 0.05", 'size = "coarse"'), "mesh option `size` = 'coarse': must be a finite positive length"),
    (("hex = true", 'hex = "yes"'), "mesh option `hex` = 'yes': must be true or false"),
    (('steel = "E=210e9,nu=0.3,rho=7850"', "steel = 7850"),
     "[materials] steel = 7850: give a library name or explicit values"),
])
@pytest.mark.parametrize("ranks", [1, pytest.param(2, marks=[pytest.mark.mpi, pytest.mark.slow])])
def test_wrong_toml_types(tmp_path, edit, match, ranks):
    """`size = "coarse"` crashed with a TypeError, `steel = 7850` under [materials] with an AttributeError
    (once per rank under MPI), `hex = "yes"` read as true. Now each is an input error (exit 2) naming the key,
    the value and the fix, printed once."""
    case = write_case(tmp_path, BAR_CASE.replace(*edit))
    proc = run_nomo(["reference", case, "-o", tmp_path / "r.h5"], ranks=ranks, check=False)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count(match) == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "building the model" not in proc.stderr


@pytest.mark.parametrize("analysis", ["linear_static", "prestressed", "buckling", "nonlinear_static", "transient"])
def test_unknown_analysis_keys_in_every_analysis(tmp_path, analysis):
    """`analysis.stepz=3` was accepted by linear_static (exit 0), and the other analyses found an unknown key only
    after meshing and assembly. Now every analysis rejects a key it does not know, naming it (exit 2), when the
    case is read: before the model is built."""
    case = write_case(tmp_path)
    sets = ["--set", f"analysis.type={analysis}", "--set", "analysis.stepz=3"]
    if analysis == "transient":
        sets += ["--set", "analysis.dt=0.001", "--set", "analysis.t_end=0.002"]
    proc = run_nomo(["reference", case, "-o", tmp_path / "r.h5", *sets], check=False)
    assert proc.returncode == 2, proc.stderr
    assert "stepz" in proc.stderr and "Traceback" not in proc.stderr
    assert "building the model" not in proc.stderr, proc.stderr
    if analysis == "linear_static":
        assert "linear_static takes no options" in proc.stderr
