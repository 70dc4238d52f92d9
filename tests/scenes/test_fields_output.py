"""`nomo simulate --fields --animation`: the field file and the movie of a scene, checked against the joint angles.

* A rigid rod on a hinge (the rod scene of test_simulate.py, a constant-torque spring and a latch): the rod is
  drawn as the uniform box of its mass properties, so its far face must sit where the recorded hinge angle
  turns it, x = R_z(θ) (1, ·, ·) m, at every field frame.
* A wing of two flexible lattice panels hinged edge to edge, falling under gravity from the horizontal: the
  animation's polygons of the outer panel's free edge must lie where the two hinge angles put it (the forward
  kinematics of the hinge chain), give or take the elastic motion of the hinge seats (which the hinge angles
  see but the frames do not) and the magnified deformation drawn.
"""
from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from PIL import Image

from multibody import GeneralizedAlpha, RevoluteJoint, System, flexible_body
from multibody.system import rotation_about
from reduction.modal_data import write_modal_data
from scenes.animation import caption, frame_polygons, render_frame, write_animation
from scenes.field_file import read_field_file
from scenes.fields import SceneFields, nice_floor
from tests.conftest import run_nomo
from tests.multibody.bodies import plate_data
from tests.scenes.test_simulate import MASS, ROD, SPRING_AND_LATCH, L, _write


def test_rod_box_follows_the_hinge_angle(tmp_path):
    scene = _write(tmp_path, ROD + SPRING_AND_LATCH)
    out = tmp_path / "run"
    p = run_nomo(["simulate", scene, "-o", out, "--fields-dt", "0.5", "--animation", "--no-plots", "--json"])
    s = json.loads(p.stdout)
    assert s["fields"]["frames"] == 7 and s["fields"]["magnification"] == 1.0   # a rigid body: nothing to magnify
    names = {f.split("/")[-1] for f in s["files"]}
    assert {"fields.xdmf", "fields.h5"} <= names and ({"animation.gif"} & names or {"animation.mp4"} & names)
    back = read_field_file(str(out / "fields.xdmf"))
    assert np.allclose(back["time"], 0.5 * np.arange(7))
    with h5py.File(out / "results.h5", "r") as h:
        t, angle = h["t"][()], h["outputs/angle.hinge"][()]
    for i, ti in enumerate(back["time"]):
        geo, dfm = back["frames"][i]["rod"]
        assert np.all(dfm == 0)
        theta = math.radians(float(np.interp(ti, t, angle)))   # ti is an output time: exact
        far = geo[np.argsort(geo @ [math.cos(theta), math.sin(theta), 0.0])[-4:]].mean(axis=0)
        # the box of the rod's mass properties: edge a = √(6 (I_yy + I_zz − I_xx)/m) along the rod (I_xx = 1e-3
        # kg·m² gives it its thickness), centred on the com at 0.5 m: the far face's centre at R_z(θ)(0.5 + a/2)
        # e_x; float32 positions (1e-7 m) and the angle to the solver's tol 1e-10 rad
        a = math.sqrt(6 * (2 * MASS * L ** 2 / 12 - 1e-3) / MASS)
        assert np.allclose(far, (L / 2 + a / 2) * np.array([math.cos(theta), math.sin(theta), 0.0]), atol=1e-6), \
            (ti, far, theta)
    # one frame rendered from the file alone (what docs/fields.md shows): the frame nearest 1.2 s is 1.0 s
    assert render_frame(str(out / "fields.xdmf"), 1.2, str(tmp_path / "frame.png"), title="rod") == 1.0
    with Image.open(tmp_path / "frame.png") as im:
        assert (np.asarray(im.convert("RGB"), dtype=float).sum(axis=2) < 600).mean() > 0.001   # the box is drawn
    gif = next(out.glob("animation.*"))
    if gif.suffix == ".gif":
        with Image.open(gif) as im:
            assert im.n_frames == 7


def test_finer_fields_dt_than_the_output_step_is_refused_before_any_work(tmp_path):
    scene = _write(tmp_path, ROD)
    p = run_nomo(["simulate", scene, "-o", tmp_path / "x", "--fields-dt", "0.001"], check=False)
    assert p.returncode == 2
    assert "--fields-dt 0.001 s is finer than the scene's output step output.dt = 0.01 s" in p.stderr
    assert not (tmp_path / "x").exists()
    p = run_nomo(["simulate", scene, "-o", tmp_path / "x", "--fields", "--fields-scale", "-2"], check=False)
    assert p.returncode == 2 and "--fields-scale -2" in p.stderr


@pytest.fixture(scope="module")
def wing(tmp_path_factory):
    """Two free-free lattice plates (2 × 1.5 × 0.025 m, 202 kg, Buckens frame) hinged along y at x = 0 and
    x = 2 m, released horizontal under gravity; 0.6 s recorded every 0.01 s."""
    folder = tmp_path_factory.mktemp("wing")
    path = str(folder / "plate.h5")
    write_modal_data(path, plate_data(6))
    p1, p2 = flexible_body(path, "p1"), flexible_body(path, "p2")
    sys = System([p1, p2], gravity=(0.0, 0.0, -9.81))
    e0, e1 = p1.markers["edge0"].point, p1.markers["edge1"].point
    h1 = sys.add_joint(RevoluteJoint("h1", sys.ground.marker("o", e0), p1.marker("edge0"), axis=(0, 1, 0)))
    h2 = sys.add_joint(RevoluteJoint("h2", p1.marker("edge1"), p2.marker("edge0"), axis=(0, 1, 0)))
    sys.set_initial(p2, position=e1 - e0)
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=0.9, output_every=10,
                           outputs={"h1": lambda st: st.joint_angle(h1), "h2": lambda st: st.joint_angle(h2)}).run(0.6)
    return {"bodies": {"p1": p1, "p2": p2}, "result": res, "paths": {"p1": path, "p2": path}, "e0": e0, "e1": e1,
            "folder": folder}


def test_the_wing_is_where_the_hinge_angles_put_it(wing):
    res = wing["result"]
    sf = SceneFields(wing["bodies"], res, wing["paths"], 0.2)
    assert np.allclose(sf.times, [0.0, 0.2, 0.4, 0.6])
    extent, peak = sf.extent_and_peak()
    s = sf.magnification()
    assert s == nice_floor(0.05 * extent / peak) and s > 1
    e0, e1 = wing["e0"], wing["e1"]
    L = e1 - e0
    p2 = sf.shapes[1]
    free_edge = np.where(np.isclose(p2.nodes[:, 0], p2.nodes[:, 0].max()))[0]
    faces = sf.faces[1]
    for i, t in enumerate(sf.times):
        k = int(np.argmin(np.abs(res.t - t)))
        th1, th2 = res.outputs["h1"][k], res.outputs["h2"][k]
        R1, R12 = rotation_about((0, 1, 0), th1), rotation_about((0, 1, 0), th1 + th2)
        # the free edge's centre by the hinge chain: e0 + R1 L + R12 (edge centre - e0)
        edge_local = p2.nodes[free_edge].mean(axis=0)
        expected = e0 + R1 @ L + R12 @ (edge_local - e0)
        # what separates them: the hinge seats' elastic motion (U q, Θ q of both panels' markers: translations
        # plus rotations over the 2 m chain, which the angles see and the frames do not) and the drawn
        # deformation scale · A Φ q of the edge
        seats = 0.0
        for b in wing["bodies"].values():
            q = res.body(b.name)["q"][k]
            for m in ("edge0", "edge1"):
                u = b.markers[m].motion @ q
                seats += np.linalg.norm(u[:3]) + 2 * np.linalg.norm(L) * np.linalg.norm(u[3:])
        geo, dfm, _ = sf.frame(i)[1]
        for scale in (1.0, s):                        # true scale, and as the animation draws it
            polys = frame_polygons(sf, i, scale)["p2"]
            drawn = {}
            for f, face in enumerate(faces):
                for c, node in enumerate(face):
                    drawn[node] = polys[f, c]
            got = np.mean([drawn[n] for n in free_edge], axis=0)
            slack = seats + scale * np.linalg.norm(dfm[free_edge], axis=1).max()
            assert np.linalg.norm(got - expected) <= slack + 1e-9, (t, scale, got, expected, slack)
    assert abs(res.outputs["h1"][-1]) > 0.3          # the wing did swing (rad), so the check is not at rest


def test_animation_frames_are_drawn_and_captioned(wing, tmp_path):
    sf = SceneFields(wing["bodies"], wing["result"], wing["paths"], 0.2)
    path = write_animation(str(tmp_path / "wing"), sf, 20.0, title="wing", frames=[0, 3])
    assert caption(0.6, 20.0) == "t = 0.60 s    deformation × 20"
    if path.endswith(".gif"):
        with Image.open(path) as im:
            assert im.n_frames == 2
            first = np.asarray(im.convert("RGB"), dtype=float)
            im.seek(1)
            last = np.asarray(im.convert("RGB"), dtype=float)
        # something is drawn (not a blank white frame) and the wing moved between the frames
        assert (first.sum(axis=2) < 600).mean() > 0.01
        assert np.abs(first - last).mean() > 1.0


def test_field_file_carries_von_mises_of_bodies_with_stress_modes(wing, tmp_path):
    """A body file with stress modes (here random ones, cells listed in another order than /mesh/cells) gives
    each frame a cell attribute von_mises = the recovery's σ_v at the frame's q, cell by cell."""
    from multibody.stress import StressRecovery
    from reduction.modal_data import ModalData, read_modal_data
    from scenes.field_file import write_field_file

    data = read_modal_data(wing["paths"]["p1"])
    cells = np.asarray(data["/mesh/cells"])
    centres = np.asarray(data["/mesh/node_coordinates"])[cells].mean(axis=1)
    perm = np.random.default_rng(3).permutation(cells.shape[0])
    values = np.random.default_rng(4).standard_normal((data.n_modes, cells.shape[0], 6)) * 1e6
    ds = {**data.datasets, "/stress_modes/values": values, "/stress_modes/cell_centres": centres[perm]}
    stressed = str(tmp_path / "plate_stress.h5")
    write_modal_data(stressed, ModalData(ds, data.attrs, stressed))
    sf = SceneFields(wing["bodies"], wing["result"], {"p1": stressed, "p2": wing["paths"]["p2"]}, 0.3)
    rec = StressRecovery(values, centres[perm])
    inverse = np.argsort(perm)                       # drawn cell j is stress cell inverse[j]
    q = wing["result"].body("p1")["q"]
    k = int(np.argmin(np.abs(wing["result"].t - 0.6)))
    geo, dfm, vm = sf.frame(2)[0]
    assert np.allclose(vm, rec.von_mises(q[k])[inverse], rtol=1e-12)
    assert sf.frame(2)[1][2] is None                 # p2's file has no stress modes
    paths = write_field_file(str(tmp_path / "f.xdmf"), sf.shapes, sf.times, sf.frames())
    back = read_field_file(paths[0])
    assert set(back["von_mises"][2]) == {"p1"}
    assert np.allclose(back["von_mises"][2]["p1"], vm, rtol=1e-6)           # float32 in the file
