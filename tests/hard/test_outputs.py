"""Case 16, outputs after long work: a failure while writing one output never loses the others or the summary,
and poor cells are warned about before anything is solved on them."""
from __future__ import annotations

import os
import re

import pytest

from tests.conftest import run_nomo
from tests.hard.conftest import litter
from tests.hard.inputs import ROD

pytestmark = pytest.mark.hard


@pytest.fixture(scope="module")
def bar_msh(tmp_path_factory):
    """The 0.4 m bar of tests/hard/inputs as a mesh file (hexahedra of 5 cm, order 1)."""
    path = tmp_path_factory.mktemp("mesh") / "bar.msh"
    run_nomo(["mesh", "bar", "--set", "length=0.4", "--set", "width=0.08", "--set", "height=0.05", "--size", "0.05",
              "--hex", "--order", "1", "-o", path])
    return path


def _frequencies(text: str) -> list[float]:
    return [float(m.group(1)) for m in re.finditer(r"^\s+\d+\s+([0-9.e+-]+)\s*$", text, re.M)]


def test_a_failed_mode_shape_write_keeps_the_summary(tmp_path, bar_msh, full_folder):
    """`nomo modes` solved, then lost everything when the mode-shape XDMF could not be written (the issue's
    order-2 mesh: "Newton method failed to converge for non-affine geometry"; here a full disk, the same path).
    Now the frequencies are printed first, the error is reported with the fix, exit 1, nothing half-written;
    and they agree with a run that writes no shapes (--no-shapes)."""
    proc = run_nomo(["modes", bar_msh, "-o", full_folder / "m.xdmf", "--n", "6"], check=False)
    assert proc.returncode == 1, proc.stderr
    assert "the mode shapes were not written" in proc.stderr and "--no-shapes" in proc.stderr
    assert "Traceback" not in proc.stderr
    freqs = _frequencies(proc.stdout)
    assert len(freqs) == 6, proc.stdout
    assert litter(full_folder) == [] and sorted(os.listdir(full_folder)) == ["filler"]
    plain = run_nomo(["modes", bar_msh, "--no-shapes", "--n", "6"])
    assert _frequencies(plain.stdout) == freqs            # one process, the same solve: the same digits
    assert "mode shapes:" not in plain.stdout and not os.path.exists(str(bar_msh)[:-4] + "-modes.xdmf")


def test_the_curved_cell_error_of_the_xdmf_writer_keeps_the_summary(bar_msh, monkeypatch, capsys):
    """The issue's own error, raised by the XDMF writer (injected: building a valid order-2 mesh with one cell
    curved just enough takes a hand-made .msh): the summary is still printed and the error reported."""
    import reference.dolfinx_compat as dfx
    from cli.main import main

    def fail(*args, **kwargs):
        raise RuntimeError("Newton method failed to converge for non-affine geometry")

    monkeypatch.setattr(dfx, "write_xdmf", fail)
    assert main(["modes", str(bar_msh), "--n", "4", "-o", str(bar_msh)[:-4] + "-curved.xdmf"]) == 1
    captured = capsys.readouterr()
    assert len(_frequencies(captured.out)) == 4
    assert "Newton method failed to converge for non-affine geometry" in captured.err and "--no-shapes" in captured.err
    assert not os.path.exists(str(bar_msh)[:-4] + "-curved.xdmf")


def test_a_failed_plot_keeps_the_other_results(tmp_path, monkeypatch):
    """A plot that fails (a font, a backend, a full disk mid-PNG) lost every result of the run with it. Now the
    plots are drawn first, a failed one is left out with a warning in the summary, the rest is published."""
    import json

    import matplotlib.figure
    from mpi4py import MPI

    from scenes.run import run_scene

    scene = tmp_path / "rod.toml"
    scene.write_text(ROD.replace("t_end = 100.0", "t_end = 0.05"))
    real = matplotlib.figure.Figure.savefig

    def savefig(self, path, *args, **kwargs):
        if "hinge" in os.path.basename(str(path)):
            raise OSError("simulated: cannot write the PNG")
        return real(self, path, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    run = run_scene(str(scene), str(tmp_path / "out"), comm=MPI.COMM_WORLD, plots=True)
    out = tmp_path / "out"
    for name in ("results.h5", "outputs.csv", "summary.json"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert any("not written (OSError: simulated: cannot write the PNG)" in w for w in summary["warnings"])
    assert summary["warnings"] == run.summary["warnings"]
    assert not list((out / "plots").glob("*hinge*")) and litter(out) == []


def test_poor_cells_are_warned_about_by_mesh_info_and_before_a_solve(tmp_path):
    """`--size inf` made a 12-cell mesh of scaled Jacobian 0.0018 without a word, and `nomo info` reported a
    worst cell of 0.0036 without a warning. Now an infinite size is refused, a size above the body's extent is
    warned about, and a mesh with cells below the poor-quality threshold is warned about by `nomo mesh`,
    `nomo info` and before `nomo modes` solves on it."""
    from meshes.checks import POOR_QUALITY

    msh = tmp_path / "coarse.msh"
    inf = run_nomo(["mesh", "bar", "--size", "inf", "-o", msh], check=False)
    assert inf.returncode == 2 and "`size` = inf: must be a finite positive length" in inf.stderr
    made = run_nomo(["mesh", "bar", "--size", "10", "-o", msh])
    assert "exceeds the body's largest extent 1 m" in made.stderr
    assert "poorly shaped cells: worst scaled Jacobian" in made.stderr
    info = run_nomo(["info", msh, "--json"])
    import json

    worst = json.loads(info.stdout)["quality"]["worst"]
    assert 0 < worst < POOR_QUALITY
    assert "warning" in json.loads(info.stdout)["quality"] and "poorly shaped cells" in info.stderr
    modes = run_nomo(["modes", msh, "--n", "2", "--no-shapes"], check=False)
    err = modes.stderr
    assert "poorly shaped cells" in err and err.index("poorly shaped cells") < err.index("assembling and solving")
