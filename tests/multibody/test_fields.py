"""Deformed bodies over time (multibody/fields.py, scenes/field_file.py): x = r + A (X + Φ q) against the nodal field.

The reconstruction test runs the same cantilever twice: nodally (`nomo reference`, the transient of
examples/reference/transient_cantilever.toml on a 0.02 m mesh, 0.05 s, the root held by its rigid fit as the
reduction's clamped frame holds it) and modally (the bar reduced with 12 eigenmodes and the 6 static modes of
the tip loads, mode shapes stored), the modal body placed at an arbitrary position and rotation with the load
turned with it. The field file's positions, turned back, must match the nodal displacement field at every node
at every field time, within the modal truncation error: the error of the modal model's own tip history
against the nodal one, measured on the same runs (the interface motion is a weighted mean of the field, so the
field's largest error bounds it from above, not below; a field error of a few times the tip's is what the
higher modes left out give; a wrong rotation, node order or mode shape gives an error of the order of the
deformation itself).
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from scipy.spatial import cKDTree

from multibody import FixedJoint, GeneralizedAlpha, MarkerLoad, System, flexible_body
from multibody.fields import body_states, box_shape, frame_times, mesh_shape, placed
from multibody.inertia import BodyInertia
from multibody.rotations import axis_angle_quaternion, quaternion_to_matrix
from reduction.modal_data import read_modal_data
from scenes.field_file import read_field_file, write_field_file
from tests.conftest import ROOT, run_nomo

BAR = """title = "cantilever bar, clamped frame at the root"
[mesh]
builder = "bar"
params = {{ length = 1.0, width = 0.02, height = 0.02 }}
size = 0.02
hex = true
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
[frame]
type = "clamped"
interface = "root"
[modes]
eigen = {eigen}
frm = ["tip"]
omega0 = 0.0
[options]
mode_shapes = true
damping = {{ type = "rayleigh", alpha = {alpha!r}, beta = {beta!r} }}
"""


def _nodal_fields(xdmf: str) -> tuple[np.ndarray, dict]:
    """(node coordinates (n, 3), {t: displacement (n, 3)}) of a DOLFINx field file, read through its XML."""
    folder = os.path.dirname(xdmf)
    root = ET.parse(xdmf).getroot()
    with h5py.File(os.path.join(folder, os.path.splitext(os.path.basename(xdmf))[0] + ".h5"), "r") as h:
        def item(el):
            return h[el.text.strip().split(":", 1)[1]][()]
        X = item(next(root.iter("Geometry")).find("DataItem"))
        fields = {}
        for g in root.iter("Grid"):
            t, att = g.find("Time"), g.find("Attribute")
            if t is not None and att is not None and att.get("Name") == "displacement":
                fields[float(t.get("Value"))] = item(att.find("DataItem"))
    return X, fields


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The nodal transient (fields every 10 steps) and the reduced bar, both on the 0.02 m mesh."""
    folder = tmp_path_factory.mktemp("fields")
    zeta, f1, f2 = 0.02, 15.0, 100.0
    w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
    alpha, beta = 2 * zeta * w1 * w2 / (w1 + w2), 2 * zeta / (w1 + w2)   # reference.analyses.transient.options
    with open(os.path.join(ROOT, "examples", "reference", "transient_cantilever.toml")) as fh:
        case = fh.read()
    for old, new in (("size = 0.01", "size = 0.02"), ('kind = "dirichlet"', 'kind = "interface"')):
        assert old in case
        case = case.replace(old, new)
    (folder / "case.toml").write_text(case)
    run_nomo(["reference", folder / "case.toml", "-o", folder / "ref.h5", "--set", "analysis.t_end=0.05",
              "--set", "analysis.field_every=10", "--quiet"])
    with h5py.File(folder / "ref.h5", "r") as f:
        t_ref, tip_ref = f["steps/time"][()], f["interfaces/tip/u"][()]
    X_ref, u_ref = _nodal_fields(str(folder / "ref_fields.xdmf"))
    (folder / "bar.toml").write_text(BAR.format(eigen=12, alpha=alpha, beta=beta))
    run_nomo(["reduce", folder / "bar.toml", "-o", folder / "bar.h5", "--quiet"])
    return {"folder": folder, "data": read_modal_data(str(folder / "bar.h5")), "t_ref": t_ref, "tip_ref": tip_ref,
            "X_ref": X_ref, "u_ref": u_ref}


def _modal_run(data, modes, r0, A0, t_end):
    """The bar held at its root marker by a ground marker placed at (r0, A0), the 100 N tip load turned by A0."""
    body = flexible_body(data, "bar", modes=modes, damping=True)
    sys = System([body])
    root, tip = body.marker("root"), body.marker("tip")
    sys.add_joint(FixedJoint("base", sys.ground.marker("base", r0 + A0 @ root.point, A0), root))
    sys.add_force(MarkerLoad("F", tip, force=A0 @ np.array([0.0, 100.0, 0.0])))
    sys.set_initial(body, position=r0, orientation=A0)
    x0 = tip.point
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0, outputs={"tip": lambda st: A0.T @ (st.marker(tip).position - r0)
                                                            - x0}).run(t_end)
    return res


def test_field_file_matches_the_nodal_transient_field(runs, tmp_path):
    data = runs["data"]
    r0 = np.array([0.3, -1.2, 2.0])
    A0 = quaternion_to_matrix(axis_angle_quaternion([1.0, 2.0, -0.5], 0.9))
    res = _modal_run(data, None, r0, A0, 0.05)
    shape = mesh_shape(data, "bar", data.n_modes)
    times = frame_times(0.0, 0.05, 0.01)
    r, A, q = body_states(res, "bar", times)
    rigid, dfm = placed(shape, r, A, q)
    paths = write_field_file(str(tmp_path / "fields.xdmf"), [shape], times,
                             ([(rigid[i], dfm[i])] for i in range(times.size)), magnification=10.0, title="bar")
    assert all(os.path.isfile(p) for p in paths)
    back = read_field_file(paths[0])
    assert np.allclose(back["time"], times) and back["magnification"] == 10.0
    # the modal nodes among the nodal field's (same mesh: same points, to rounding of 1 m coordinates)
    X_ref, u_ref = runs["X_ref"], runs["u_ref"]
    dist, match = cKDTree(X_ref).query(shape.nodes)
    assert dist.max() < 1e-9
    # the tip history's truncation error: modal vs nodal interface motion, over the run
    tip_ref = runs["tip_ref"][:, 0:3]
    assert np.allclose(res.t, runs["t_ref"], rtol=0, atol=1e-9)
    tip_err = np.abs(res.outputs["tip"] - tip_ref).max() / np.abs(tip_ref).max()
    peak = max(np.abs(u).max() for u in u_ref.values())
    for i, t in enumerate(times[1:], start=1):
        geo, dfm = back["frames"][i]["bar"]
        # the rigid placement alone puts the nodes at r0 + A0 X (float32: 7 digits of ~2.5 m)
        assert np.abs(geo - (r0 + shape.nodes @ A0.T)).max() < 1e-6
        # the deformation turned back into body axes (stored apart from the placement: float32 keeps 7 digits
        # of it, not of the 2.5 m positions)
        u_modal = dfm.astype(float) @ A0
        key = min(u_ref, key=lambda s: abs(s - t))
        assert abs(key - t) < 1e-9
        err = np.abs(u_modal - u_ref[key][match]).max() / peak
        assert err < 3 * tip_err, (f"t = {t:g} s: field differs by {err:.2e} of the peak deformation, the "
                                          f"tip history by {tip_err:.2e}")


def test_fewer_modes_give_a_larger_field_error(runs):
    """The comparison sees truncation: 2 eigenmodes miss the higher bending modes a step load excites."""
    data = runs["data"]
    X_ref, u_ref = runs["X_ref"], runs["u_ref"]
    t = 0.03
    key = min(u_ref, key=lambda s: abs(s - t))
    errs = []
    for modes in (2, None):
        res = _modal_run(data, modes, np.zeros(3), np.eye(3), t)
        shape = mesh_shape(data, "bar", data.n_modes)
        _, A, q = body_states(res, "bar", [t])
        qq = np.zeros((1, data.n_modes))
        qq[:, :q.shape[1]] = q
        _, dfm = placed(shape, np.zeros((1, 3)), A, qq)
        match = cKDTree(X_ref).query(shape.nodes)[1]
        errs.append(np.abs(dfm[0] - u_ref[key][match]).max() / np.abs(u_ref[key]).max())
    assert errs[0] > 10 * errs[1], errs


def test_box_of_a_rigid_body_has_its_inertia():
    """The box drawn for a rigid body: 8 corners whose uniform box has the body's mass properties."""
    a = np.array([0.4, 1.0, 2.5])
    m = 12.0
    R = quaternion_to_matrix(axis_angle_quaternion([0.3, -1.0, 0.2], 0.7))
    Ic = R @ np.diag(m / 12 * np.array([a[1] ** 2 + a[2] ** 2, a[0] ** 2 + a[2] ** 2, a[0] ** 2 + a[1] ** 2])) @ R.T
    c = np.array([1.0, 2.0, -0.5])
    shape = box_shape("box", BodyInertia.rigid(m, c, Ic))
    assert shape.nodes.shape == (8, 3) and shape.kind == "box"
    assert np.allclose(shape.nodes.mean(axis=0), c, atol=1e-12)
    edges = sorted(np.linalg.norm(shape.nodes[j] - shape.nodes[0]) for j in (1, 3, 4))
    assert np.allclose(edges, sorted(a), rtol=1e-10)
    # positively oriented hexahedron: (n1 - n0) × (n3 - n0) · (n4 - n0) > 0
    n = shape.nodes
    assert np.cross(n[1] - n[0], n[3] - n[0]) @ (n[4] - n[0]) > 0
    assert shape.boundary_faces().shape == (6, 4)


def test_states_between_output_times_are_interpolated():
    """A body turning at a constant rate about z, sampled every 0.1 s: exact at the samples, and between them
    nlerp's angle error, at most 4e-3 (ωΔt)³ (its largest value over a step, found on a grid of the step), is
    below (ωΔt)³/100."""
    from multibody.result import Counters, SimulationResult

    t = np.linspace(0.0, 1.0, 11)
    om = 0.5
    x = np.zeros((t.size, 8))
    x[:, 0] = 2.0 * t
    x[:, 3:7] = np.array([axis_angle_quaternion([0, 0, 1], om * s) for s in t])
    x[:, 7] = t ** 2
    res = SimulationResult(t, x, np.zeros((t.size, 7)), [], {}, Counters(), 0.1, 1.0, layout={"b": (slice(0, 8),
                                                                                                       slice(0, 7))})
    times = np.array([0.0, 0.275, 0.5, 1.0])
    r, A, q = body_states(res, "b", times)
    assert np.allclose(r[:, 0], 2.0 * times)
    exact = quaternion_to_matrix(np.array([axis_angle_quaternion([0, 0, 1], om * s) for s in times]))
    assert np.abs(A - exact).max() < (om * 0.1) ** 3 / 100      # entries move by at most the angle error
    assert np.abs(A[1] - exact[1]).max() > 0                     # (and nlerp is not exact in between)
    assert np.allclose(A[[0, 2, 3]], exact[[0, 2, 3]], atol=1e-14)
    assert abs(q[1, 0] - 0.275 ** 2) <= 0.1 ** 2 / 4           # linear interpolation of t²: error ≤ Δt²/4
    with pytest.raises(Exception, match="outside the run"):
        body_states(res, "b", [1.5])


def test_cells_are_checked_and_an_old_file_is_named():
    """/mesh/cells round-trips through validate; bad ones and their absence are named with the fix."""
    from core.errors import InputError
    from reduction.modal_data import ModalData, validate
    from tests.multibody.bodies import plate_data

    data = plate_data(4)
    shape = mesh_shape(data, "plate", 4)
    assert shape.cells.shape == (8 * 6 * 1, 8) and shape.nodes.shape == (9 * 7 * 2, 3)
    # the lattice grid's faces on its surface: 2·(8·6) + 2·(8·1) + 2·(6·1) quads
    assert shape.boundary_faces().shape == (2 * 48 + 2 * 8 + 2 * 6, 4)
    for bad, words in ((data["/mesh/cells"][:, :5], "shape"), (data["/mesh/cells"] + 200, "outside the 126 nodes")):
        with pytest.raises(InputError, match=words):
            validate(ModalData({**data.datasets, "/mesh/cells": bad}, data.attrs, "p.h5"), "p.h5")
    old = ModalData({k: v for k, v in data.datasets.items() if k != "/mesh/cells"}, data.attrs, "p.h5")
    with pytest.raises(InputError, match="p.h5: no /mesh/cells .* older nomo"):
        mesh_shape(old, "plate", 4)


@pytest.mark.mpi
@pytest.mark.slow
def test_cells_and_shapes_are_the_same_on_two_ranks(runs, tmp_path):
    """`nomo reduce` on 2 ranks numbers nodes and cells otherwise but draws the same body: the same cells (as sets
    of corner coordinates, positively oriented) and, node by node, the same mode shapes. The square bar's bending
    modes come in pairs of equal frequency, each pair defined up to a rotation within it: the first two pairs'
    spans are compared (orthonormalised, projected; a wrong node order leaves O(1))."""
    run_nomo(["reduce", runs["folder"] / "bar.toml", "-o", tmp_path / "bar2.h5", "--quiet"], ranks=2)
    one, two = runs["data"], read_modal_data(str(tmp_path / "bar2.h5"))
    s1, s2 = mesh_shape(one, "bar", one.n_modes), mesh_shape(two, "bar", two.n_modes)
    dist, match = cKDTree(s1.nodes).query(s2.nodes)
    assert dist.max() < 1e-12

    def corner_sets(s):
        return {tuple(sorted(map(tuple, np.round(s.nodes[c], 9)))) for c in s.cells}

    assert corner_sets(s1) == corner_sets(s2)
    n = s2.nodes[s2.cells]
    assert (np.einsum("ij,ij->i", np.cross(n[:, 1] - n[:, 0], n[:, 3] - n[:, 0]), n[:, 4] - n[:, 0]) > 0).all()
    for pair in (slice(0, 2), slice(2, 4)):
        Qa = np.linalg.qr(s1.modes[match][..., pair].reshape(-1, 2))[0]
        Qb = np.linalg.qr(s2.modes[..., pair].reshape(-1, 2))[0]
        # the eigensolver's tolerance (residuals ~1e-10 relative) bounds the difference of the spans
        assert np.abs(Qa @ (Qa.T @ Qb) - Qb).max() < 1e-6
