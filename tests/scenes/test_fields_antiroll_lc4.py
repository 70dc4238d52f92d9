"""Deformed bodies on the anti-roll bar (`nomo simulate --fields`): x = r + A (X + Φ q) against the nodal
transient's displacement field, load case 4 in the linear range.

The scene and the reference are those of test_antiroll_lc4.py and test_stress_recovery.py (the library
scene at 0.01 N, scaled by 1e5 to the reference's 1000 N; mesh.size 19 mm, P2 tetrahedra; the same step
0.5 ms), here over 0.15 s (the start transient and the rise of the load to 0.81 of its peak), with field
frames every 0.025 s and the reference's displacement field at the same times (every 50 steps).

Two checks. (1) The field file is the modal route: its geometry is r + A X and its deformation A Φ q for the
body's recorded frame (r, A) and modal coordinates q at each frame time, to the file's single precision.
(2) The route gives the nodal field: at 0.01 N the bar moves by ~1 µm, and the file's single-precision
geometry (7 digits of the 0.6 m coordinates, 4e-8 m) would hide a few per cent of that, so the comparison
rebuilds x − X = r + (A − I) X + A Φ q in double precision from the same (r, A, q), and compares it with
the nodal displacement at every node the body draws, as a fraction of the peak nodal displacement. The
bound is the modal truncation error, measured on the same runs: the error of the modal model's own
history of point 20 (an interface motion, the rigid fit of its patch) against the nodal one, both
normalised by their peak. Model F's frm at every interface's carried forces span the quasi-static
deformation under the joint reactions and the load, so what is left is the higher modes' dynamic part and
the two schemes' phase (test_antiroll_lc4.py: 1.6e-5 of the peak), which can be larger in the field than
at a patch mean where the deformation is local (at the eyes and seats): the bound is 3 times the point's
error, as on the cantilever (tests/multibody/test_fields.py), where a wrong rotation, node order or mode
shape gives an error of the order of the deformation itself. Measured (Debian 12, 1 rank): field 4.4e-6
of the 0.082 m peak, point 20 4.6e-6. Run time ~21 s (the reference ~8 s).
"""
from __future__ import annotations

import h5py
import numpy as np
import pytest
from mpi4py import MPI
from scipy.spatial import cKDTree

from multibody.fields import mesh_shape, placed
from multibody.rotations import quaternion_to_matrix
from reduction.modal_data import read_modal_data
from scenes.field_file import read_field_file
from tests.conftest import run_nomo
from tests.multibody.test_fields import _nodal_fields
from tests.scenes.test_antiroll_lc4 import AMPLITUDE, CASE, DT, MESH_SIZE, REFERENCE_AMPLITUDE, small_amplitude_scene

T_END = 0.15
FIELD_DT = 0.025
pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="one process reads the files it compares")


def test_field_file_matches_the_nodal_transient_field_of_the_bar(tmp_path):
    scene = small_amplitude_scene(tmp_path)
    run_nomo(["simulate", scene, "-o", tmp_path / "sim", "--cache", tmp_path / "cache", "--set", f"t_end={T_END}",
              "--set", f"dt={DT}", "--set", f"output.dt={DT}", "--body-set", f"mesh.size={MESH_SIZE}",
              "--fields", "--fields-dt", str(FIELD_DT), "--no-plots", "--quiet"])
    every = round(FIELD_DT / DT)
    run_nomo(["reference", CASE, "-o", tmp_path / "ref.h5", "--set", f"mesh.size={MESH_SIZE}",
              "--set", f"analysis.t_end={T_END}", "--set", f"analysis.dt={DT}",
              "--set", f"analysis.field_every={every}", "--quiet"])
    X_ref, u_ref = _nodal_fields(str(tmp_path / "ref_fields.xdmf"))
    (modal_file,) = (tmp_path / "cache").glob("*.h5")
    data = read_modal_data(str(modal_file))
    shape = mesh_shape(data, "bar", data.n_modes)
    dist, match = cKDTree(X_ref).query(shape.nodes)
    assert dist.max() < 1e-9                       # the drawn corners are nodes of the nodal field's mesh
    scale = REFERENCE_AMPLITUDE / AMPLITUDE
    with h5py.File(tmp_path / "sim" / "results.h5", "r") as h:
        t = h["t"][()]
        x0, x1 = h["states"].attrs["bar.x"]
        x = h["states/x"][()]
        p20 = np.column_stack([h[f"outputs/bar.p20.{c}"][()] for c in "xyz"]) * scale
    with h5py.File(tmp_path / "ref.h5", "r") as h:
        t_ref, p20_ref = h["steps/time"][()], h["interfaces/p20/u"][()]
    assert np.allclose(t, t_ref, rtol=0, atol=1e-9)        # the same step: the same times
    p20_err = np.abs(p20 - p20_ref).max() / np.abs(p20_ref).max()
    back = read_field_file(str(tmp_path / "sim" / "fields.xdmf"))
    assert np.allclose(back["time"], np.arange(0.0, T_END + 1e-9, FIELD_DT), rtol=0, atol=1e-9)
    peak = max(np.abs(u).max() for u in u_ref.values())
    extent = np.abs(shape.nodes).max()
    errs = {}
    for i, tf in enumerate(back["time"]):
        k = int(np.argmin(np.abs(t - tf)))
        assert abs(t[k] - tf) < 1e-9                # a frame time is a step of the run: no interpolation
        r, A, q = x[k:k + 1, x0:x0 + 3], quaternion_to_matrix(x[k:k + 1, x0 + 3:x0 + 7]), x[k:k + 1, x0 + 7:x1]
        rigid, dfm = placed(shape, r, A, q)
        geo_f, dfm_f = back["frames"][i]["bar"]
        # (1) the file holds the route's numbers, rounded to single precision (2^-24 of each quantity's scale)
        assert np.abs(geo_f - rigid[0]).max() <= 2.0 ** -23 * extent
        assert np.abs(dfm_f - dfm[0]).max() <= 2.0 ** -23 * max(np.abs(dfm[0]).max(), 1e-300)
        # (2) the deformation against the nodal field, rebuilt in double precision
        u_modal = scale * (r[0] + shape.nodes @ (A[0] - np.eye(3)).T + dfm[0])
        key = min(u_ref, key=lambda s: abs(s - tf))
        assert abs(key - tf) < 1e-9
        errs[tf] = np.abs(u_modal - u_ref[key][match]).max() / peak
    worst = max(errs.values())
    assert peak > 1e-3                             # the reference moved (m): the comparison is not of zeros
    assert worst < 3 * p20_err, (
        f"field differs by {worst:.2e} of the peak {peak:.3g} m (per frame {errs}); point 20 by {p20_err:.2e}")
