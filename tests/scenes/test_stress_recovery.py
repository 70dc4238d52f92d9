"""Stress recovery from modal coordinates (multibody/stress.py, output quantity "stresses") against the nodal
transient's stresses: the anti-roll bar, load case 4, in the linear range.

The scene and the reference are those of test_antiroll_lc4.py (the library scene at 0.01 N, scaled by 1e5 to the
reference's 1000 N; mesh.size 19 mm, P2 tetrahedra; the same step 0.5 ms) over 0.3 s (the start transient and
the first load peak at 0.25 s), the bar reduced with options.stress_modes = true. The nodal side: the displacement
field the reference writes every 0.05 s (its XDMF: all P2 nodes, the mesh's geometry being quadratic), turned
into cell-mean stresses by the same projection the stress modes use (reference.stress_modes.CellStress) on the
same mesh. The von Mises stress of every cell at every field time must agree within 5 % of the peak (the issue's
criterion). What separates them is what separates the displacements, model F's truncation and the two schemes'
phase (test_antiroll_lc4.py: 1.6e-5 of the peak displacement), plus the frequency-response modes' stress error,
larger than their displacement error where the stress is local (bending at the eyes and seats). Measured
(Debian 12, 1 rank): 1.8e-4 of the 351 MPa peak at 0.25 s; the summary's peak (over every 0.5 ms output step)
352.7 MPa at 0.2545 s. Run time ~15 s of CPU (the reference ~10 s).
"""
from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from mpi4py import MPI
from scipy.spatial import cKDTree

from multibody.stress import StressRecovery, von_mises
from reduction.modal_data import read_modal_data
from tests.conftest import run_nomo
from tests.scenes.test_antiroll_lc4 import AMPLITUDE, CASE, DT, MESH_SIZE, REFERENCE_AMPLITUDE, small_amplitude_scene

T_END = 0.3
pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="one process reads the files it compares")


def test_von_mises_of_simple_states():
    """Uniaxial σ → |σ|; pure shear τ → √3 τ; hydrostatic → 0."""
    s = np.array([[200e6, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 50e6], [7e6, 7e6, 7e6, 0, 0, 0]])
    assert np.allclose(von_mises(s), [200e6, np.sqrt(3) * 50e6, 0.0], rtol=1e-14, atol=1e-6)


def _nodal_cell_stresses(folder):
    """{t: (cells, 6)} cell-mean stresses of the reference's field snapshots, and the cells' centres."""
    from reference import dolfinx_compat as dfx
    from reference.case import load_case
    from reference.model import build_model
    from reference.stress_modes import CellStress

    xdmf = folder / "ref_fields.xdmf"
    root = ET.parse(xdmf).getroot()
    with h5py.File(folder / "ref_fields.h5", "r") as h:
        def item(el):
            return h[el.text.strip().split(":", 1)[1]][()]
        X = item(next(root.iter("Geometry")).find("DataItem"))
        fields = {float(g.find("Time").get("Value")): item(g.find("Attribute/DataItem"))
                  for g in root.iter("Grid") if g.find("Time") is not None
                  and g.find("Attribute").get("Name") == "displacement"}
    model = build_model(load_case(CASE, {"mesh.size": MESH_SIZE}), MPI.COMM_SELF)
    eb = model.eb
    dist, match = cKDTree(X).query(eb.owned_node_coordinates())
    assert dist.max() < 1e-9                       # the same P2 nodes
    cs = CellStress(eb)
    u = eb.function("u")
    vec = dfx.petsc_vec(u)
    out = {}
    for t, field in fields.items():
        vec.setArray(field[match].reshape(-1))
        out[t] = cs(vec)
    return out, cs.centres


def test_von_mises_matches_the_nodal_transient(tmp_path):
    scene = small_amplitude_scene(tmp_path)
    p = run_nomo(["simulate", scene, "-o", tmp_path / "sim", "--cache", tmp_path / "cache", "--set", f"t_end={T_END}",
                  "--set", f"dt={DT}", "--set", f"output.dt={DT}", "--set", 'output.quantities=["stresses"]',
                  "--body-set", f"mesh.size={MESH_SIZE}", "--body-set", "options.stress_modes=true", "--no-plots",
                  "--json"])
    summary = json.loads(p.stdout)
    run_nomo(["reference", CASE, "-o", tmp_path / "ref.h5", "--set", f"mesh.size={MESH_SIZE}",
              "--set", f"analysis.t_end={T_END}", "--set", f"analysis.dt={DT}", "--set", "analysis.field_every=100",
              "--quiet"])
    nodal, centres = _nodal_cell_stresses(tmp_path)
    (modal_file,) = (tmp_path / "cache").glob("*.h5")
    data = read_modal_data(str(modal_file))
    rec = StressRecovery.from_modal_data(data, "bar", data.n_modes)
    dist, cell = cKDTree(rec.centres).query(centres)
    assert dist.max() < 1e-9                       # the same cells
    scale = REFERENCE_AMPLITUDE / AMPLITUDE
    with h5py.File(tmp_path / "sim" / "results.h5", "r") as h:
        t = h["t"][()]
        x0, x1 = h["states"].attrs["bar.x"]
        q = h["states/x"][:, x0 + 7:x1]
        vm_max = h["outputs/von_mises.bar.max"][()]
        vm_p7 = h["outputs/von_mises.bar.p7"][()]
    # the outputs are the recovery's: the body's largest cell and the cell nearest to marker p7
    k = int(np.argmin(np.abs(t - 0.25)))
    assert np.isclose(vm_max[k], rec.von_mises(q[k]).max(), rtol=1e-12)
    assert np.isclose(vm_p7[k], rec.von_mises(q[k])[rec.nearest_cell(data.attrs["/interfaces/p7"]["point"])],
                      rtol=1e-12)
    peak = max(von_mises(s).max() for s in nodal.values())
    errs = []
    for tn, s in nodal.items():
        kk = int(np.argmin(np.abs(t - tn)))
        assert abs(t[kk] - tn) < 1e-9
        vm_modal = scale * rec.von_mises(q[kk])[cell]
        errs.append(np.abs(vm_modal - von_mises(s)).max() / peak)
    assert max(errs) < 0.05, f"von Mises differs by {max(errs):.2%} of the peak {peak / 1e6:.1f} MPa"
    # the summary's peak over the body and the run: where and when the nodal field has it, within 5 %
    sp = summary["stress_peaks"]["bar"]
    tn_peak = max(nodal, key=lambda tn: von_mises(nodal[tn]).max())
    assert abs(sp["t"] - tn_peak) <= 0.05 + 1e-9           # the nodal snapshots are 0.05 s apart
    assert abs(scale * sp["value_pa"] / peak - 1) < 0.05
    assert np.linalg.norm(np.array(sp["at_m"]) - centres[np.argmax(von_mises(nodal[tn_peak]))]) < 0.1
    assert os.path.isfile(tmp_path / "sim" / "summary.json")


def test_stresses_without_stress_modes_are_refused_before_any_work(tmp_path):
    scene = small_amplitude_scene(tmp_path)
    for extra, words in ((["--set", 'output.quantities=["stresses"]'], "output quantity 'stresses' reads its stress "
                          "modes"), (["--fields"], "--fields draws its mode shapes")):
        body_set = [] if extra[0] == "--set" else ["--body-set", "options.mode_shapes=false"]
        p = run_nomo(["simulate", scene, "-o", tmp_path / "x", "--cache", tmp_path / "cache", *extra, *body_set],
                     check=False)
        assert p.returncode == 2, p.stderr
        assert words in p.stderr and "options." in p.stderr and "=true" in p.stderr, p.stderr
        assert not (tmp_path / "cache").exists() and not (tmp_path / "x").exists()
