"""`nomo reduce` and `nomo info BODY.h5` end to end: summary, file, 1 vs 2 ranks, input errors, examples."""
from __future__ import annotations

import glob
import json
import os

import numpy as np
import pytest

from reduction.body_file import load_body_file
from reduction.modal_data import read_modal_data
from tests.conftest import ROOT, run_nomo, run_nomo_json

BODY = """
title = "cli test bar"
[mesh]
builder = "bar"
params = { length = 0.4, width = 0.08, height = 0.05 }
size = 0.025
hex = true
order = 1
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
carries = "forces"
[modes]
eigen = 4
frm = "all-interfaces"
omega0 = "half-first"
omega_max_hz = 30000.0
[options]
mode_shapes = true
damping = { type = "rayleigh", beta = 1e-6 }
"""


@pytest.fixture(scope="module")
def body(tmp_path_factory):
    path = tmp_path_factory.mktemp("reduce") / "bar.toml"
    path.write_text(BODY)
    return path


@pytest.fixture(scope="module")
def serial(body):
    out = body.with_name("bar1.h5")
    return run_nomo_json(["reduce", body, "-o", out, "--exudyn", body.with_name("bar1.npz")]), out


def test_summary_and_file(serial):
    s, out = serial
    kinds = [f["kind"] for f in s["frequencies_hz"]]
    f = np.array([x["frequency_hz"] for x in s["frequencies_hz"]])
    # 4 eigenmodes, then 9 frm (root: 6 loads, tip: 3) minus those above 30 kHz, each named with its reason.
    assert kinds[:4] == ["eigen"] * 4 and set(kinds[4:]) == {"frm"}
    assert s["n_modes"] == len(kinds) == 13 - len(s["dropped"])
    assert all("above" in d["reason"] and d["value"] > 30000.0 for d in s["dropped"])
    assert np.all(np.diff(f[:4]) > 0) and np.all(np.diff(f[4:]) > 0) and f[4:].max() <= 30000.0
    assert s["n_dofs"] == 4455 and s["ranks"] == 1 and s["wall_s"] > 0
    assert {"assembly", "eigen", "frm", "invariants", "file"} <= set(s["timings_s"])
    assert s["mass_kg"] == pytest.approx(7850 * 0.4 * 0.08 * 0.05, rel=1e-12)
    assert s["frame_coupling"]["translational"] < 1e-10 and s["frame_coupling"]["rotational"] < 1e-10
    data = read_modal_data(str(out))
    assert np.array_equal(data.frequencies_hz, f) and data.kinds == kinds
    assert data["/modes/shapes"].shape == (4455, len(f))
    assert os.path.isfile(s["exudyn_file"])


def test_info_lists_the_modal_data_file(serial):
    s, out = serial
    info = run_nomo_json(["info", out])
    assert info["schema"] == "nomo-modal/1" and info["n_modes"] == s["n_modes"]
    assert [m["kind"] for m in info["modes"]] == [f["kind"] for f in s["frequencies_hz"]]
    assert set(info["interfaces"]) == {"root", "tip"} and info["interfaces"]["tip"]["carries"] == "forces"
    assert info["datasets"]["/invariants/inertia"] == [3, 3]
    assert info["damping"]["model"] == "rayleigh"
    assert len(info["provenance"]["mesh_hash"]) == 64 and "nomo reduce" in info["provenance"]["command_line"]
    text = run_nomo(["info", out]).stdout
    assert "nomo-modal/1" in text and "/invariants/psi_tilde_m_psi_tilde" in text and "tip" in text


@pytest.mark.mpi
def test_two_ranks_give_the_serial_modes(body, serial):
    """Frequencies to 1e-8 relative (same discrete problem, eigen residuals ~1e-10 give eigenvalues ~1e-12);
    interface motions Bᵀφ, which do not depend on the partition's DOF numbering, equal up to each mode's sign
    to 1e-8 of the column's largest entry."""
    s1, out1 = serial
    out2 = body.with_name("bar2.h5")
    s2 = run_nomo_json(["reduce", body, "-o", out2], ranks=2)
    assert s2["ranks"] == 2 and s2["n_dofs"] == s1["n_dofs"] and s2["n_modes"] == s1["n_modes"]
    f1 = np.array([x["frequency_hz"] for x in s1["frequencies_hz"]])
    f2 = np.array([x["frequency_hz"] for x in s2["frequencies_hz"]])
    assert np.max(np.abs(f2 / f1 - 1)) < 1e-8, np.abs(f2 / f1 - 1)
    d1, d2 = read_modal_data(str(out1)), read_modal_data(str(out2))
    for name in ("root", "tip"):
        a, b = d1[f"/interfaces/{name}/motion"], d2[f"/interfaces/{name}/motion"]
        sign = np.sign(np.sum(a * b, axis=0))
        err = np.abs(a - sign * b).max(axis=0) / np.abs(a).max(axis=0)
        assert err.max() < 1e-8, (name, err)
    for key in ("/invariants/inertia", "/invariants/mass", "/reduced/stiffness"):
        assert np.allclose(d1[key], d2[key], rtol=1e-10, atol=1e-10 * np.abs(d1[key]).max()), key


@pytest.mark.parametrize("edit, message", [
    (("[modes]", "[modes]\nbogus = 1"), "unknown key 'bogus' in [modes]"),
    (("[modes]", "[frame]\ntype = \"clamped\"\ninterface = \"nowhere\"\n[modes]"),
     "needs interface = one of root, tip (got 'nowhere')"),
    (("eigen = 4", "recipe = \"F\""), "recipe = \"F\" needs omega_a_hz"),
    (("carries = \"forces\"", "carries = \"moments\""), "interfaces.tip.carries = 'moments'"),
    (("frm = \"all-interfaces\"", "frm = [\"tip\", \"elbow\"]"), "modes.frm names interface 'elbow'"),
    (("beta = 1e-6", "ratio = 0.1"), "type = \"rayleigh\" takes alpha"),
])
def test_input_errors_name_key_and_fix(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text(BODY.replace(*edit, 1))
    proc = run_nomo(["reduce", path, "-o", tmp_path / "bad.h5"], check=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and str(path) in proc.stderr, proc.stderr
    assert not (tmp_path / "bad.h5").exists()


def test_output_and_export_arguments_are_checked(body, tmp_path):
    proc = run_nomo(["reduce", body, "-o", tmp_path / "bar.hdf"], check=False)
    assert proc.returncode == 2 and "ending in .h5" in proc.stderr
    no_shapes = tmp_path / "noshapes.toml"
    no_shapes.write_text(BODY.replace("mode_shapes = true", "mode_shapes = false"))
    proc = run_nomo(["reduce", no_shapes, "--exudyn", tmp_path / "x.npz"], check=False)
    assert proc.returncode == 2 and "mode_shapes = true" in proc.stderr


EXAMPLES = sorted(glob.glob(os.path.join(ROOT, "examples", "bodies", "*.toml")))


@pytest.mark.parametrize("path", EXAMPLES, ids=[os.path.basename(p) for p in EXAMPLES])
def test_example_body_files_validate(path):
    bf = load_body_file(path)
    assert bf.carries and (bf.recipe.eigen or bf.recipe.recipe == "F")


def test_the_examples_are_there():
    names = {os.path.basename(p) for p in EXAMPLES}
    assert {"panel.toml", "yoke.toml", "antiroll_bar_lc3_F.toml"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[os.path.basename(p) for p in EXAMPLES])
def test_example_reduces_and_matches_a_free_free_modal_analysis(path, tmp_path):
    """Each example runs; its eigenmodes are `nomo modes`' free-free frequencies of the same mesh (a
    separate command: modal_analysis with its own rigid-mode deflation) to 1e-8, its mass is the mesh's
    volume integral of ρ (nomo info), and the modes satisfy the Buckens conditions to 1e-10."""
    s = run_nomo_json(["reduce", path, "-o", tmp_path / "body.h5"])
    assert s["frame_coupling"]["translational"] < 1e-10 and s["frame_coupling"]["rotational"] < 1e-10
    bf = load_body_file(path)
    msh = tmp_path / "body.msh"
    run_nomo(["mesh", bf.case.mesh.builder, "-o", msh])
    eigen = [f["frequency_hz"] for f in s["frequencies_hz"] if f["kind"] == "eigen"]
    modes = run_nomo_json(["modes", msh, "--n", len(eigen), "-o", tmp_path / "modes.xdmf"])
    assert np.max(np.abs(np.array(eigen) / np.array(modes["frequencies_hz"]) - 1)) < 1e-8
    info = run_nomo_json(["info", msh])
    assert s["mass_kg"] == pytest.approx(info["mass_kg"], rel=1e-10)
