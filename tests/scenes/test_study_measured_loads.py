"""A scene study variant whose participation selection takes the interface loads measured in the reference run
(`[reference] loads_at`, `select = {count = N, loads = "measured", points = [...]}`: scenes/study/measured_loads.py).

The scene: a small free-free steel bar (0.3 x 0.06 x 0.04 m, the box [0, 0.06] x [0, 0.04] x [0, 0.3], 3 em)
hinged to the ground at its root about x, turned by a constant torque τ = 1 N·m against a spring–damper
from a ground anchor to its tip along y (k = 1860 N/m, c = 118 N·s/m). About the hinge the bar's inertia is
I = m (L²/3 + h²/12) = 0.170 kg·m² (m = 5.65 kg, L = 0.3 m, h = 0.04 m), its stiffness k L² = 167 N·m and
damping c L² = 10.6 N·m·s: ω = 31.4 rad/s, ζ = 0.99. At t = 0.5 s the swing has decayed to
(1 + ωt) e^{−ζωt} ≈ 3e-6 of its amplitude and the elastic modes (kHz, integrated with ρ∞ = 0.5 over 50 steps)
to 0.5⁵⁰: the bar is in static equilibrium. The moments about the hinge then give the closed form of the
body-frame loads: the spring pulls the tip with F_y = τ / L (exactly in the body frame, whose z stays along
the bar), the hinge holds −F at the root and carries no moment about its axis, so the root's M_x is the
drive torque τ.

The fifth-variant analogue selects 2 of 6 free-free eigenmodes for the loads at t = 0.25 s and 0.5 s. The
loads lie in the bar's y-z plane of mirror symmetry (x = 0.03 m; the mesh is mirror-symmetric too), so the
deformation is even in x: the three candidates odd in x (two x-bending modes and torsion) have no share,
and both kept modes move the tip within the plane (u_y, u_z, φ_x), which the symmetry says, not the code.
"""
from __future__ import annotations

import glob
import json

import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from scenes.study.run import run_study
from scenes.study.schema import load_study

TAU, L = 1.0, 0.3

BAR = """
title = "bar"
[mesh]
builder = "bar"
params = {length = 0.3, width = 0.06, height = 0.04}
size = 0.03
hex = true
order = 1
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
[modes]
eigen = 3
frm = "none"
"""

SCENE = f"""
[scene]
t_end = 0.5
effects = ["flexibility"]
[output]
dt = 0.01
[solver]
dt = 0.01
rho_inf = 0.5
[ground.markers]
anchor = [0.03, 0.32, 0.3]
[bodies.bar]
kind = "flexible"
body = "bar.toml"
[[joints]]
name = "root"
type = "revolute"
body1 = "ground"
body2 = "bar"
marker2 = "root"
axis = [1.0, 0.0, 0.0]
[[forces]]
name = "drive"
type = "constant_torque"
joint = "root"
torque = {TAU}
[[forces]]
name = "spring"
type = "spring_damper"
body1 = "ground"
marker1 = "anchor"
body2 = "bar"
marker2 = "tip"
stiffness = 1860.0
damping = 118.0
length = 0.3
"""

PF2 = ('"mode_sets.pf2" = { eigen = 6, frm = "none", select = { count = 2, loads = "measured", '
       'points = ["root", "tip"] } }\n"variants.pf2" = { modes = { bar = "pf2" } }\n')

STUDY = """
title = "a bar held by a spring: participation factors from the measured loads"
[reference]
scene = "scene.toml"
levels = [{dt = 0.01}, {dt = 0.005}]
tolerance = 0.05
loads_at = [0.25, 0.5]
[outputs]
markers = ["bar.tip"]
[variants.em3]
kind = "scene"
[variants.pf2]
kind = "scene"
variant = "pf2"
[variants.pf2.set]
""" + PF2


def _files(folder, study=STUDY):
    (folder / "bar.toml").write_text(BAR)
    (folder / "scene.toml").write_text(SCENE)
    (folder / "study.toml").write_text(study)
    return str(folder / "study.toml")


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    folder = tmp_path_factory.mktemp("measured-loads")
    out = folder / "out"
    return out, run_study(load_study(_files(folder)), str(out), comm=MPI.COMM_WORLD)


def test_the_reference_measures_the_static_loads(studied):
    out, summary = studied
    with open(out / "variants" / "reference_level_2.json") as f:
        measured = json.load(f)["cases"]["scene"]["interface_loads"]
    assert [s["t"] for s in measured] == [0.25, 0.5]
    root = np.array(measured[1]["bodies"]["bar"]["root"])
    tip = np.array(measured[1]["bodies"]["bar"]["tip"])
    # The closed form at equilibrium. What is left of the transient at 0.5 s is ~3e-6 of the loads (the module
    # docstring), the elastic tip deflection F L³/(3 E I) = 0.5 µm moves the arm by 1.5e-6 of L: 1e-4 of τ/L
    # bounds both with a margin of 30.
    assert abs(tip[1] - TAU / L) <= 1e-4 * TAU / L, tip
    assert np.abs(tip[3:]).max() == 0.0                       # a spring end applies no moment
    assert np.abs(root[:3] + tip[:3]).max() <= 1e-4 * TAU / L, (root, tip)
    assert abs(root[3] - TAU) <= 1e-4 * TAU and np.abs(root[4:]).max() <= 1e-4 * TAU, root


def test_the_variant_selects_from_the_measured_loads(studied):
    from reduction.modal_data import read_modal_data

    out, summary = studied
    assert summary["failed"] == []
    pf2 = next(v for v in summary["variants"] if v["name"] == "pf2")
    assert pf2["cost"]["n_modes"] == 2
    chosen = []
    for path in glob.glob(str(out / "cache" / "*.h5")):
        data = read_modal_data(path)
        sel = data.provenance()["modes_json"].get("selection")
        if sel is not None:
            chosen.append((data, sel))
    assert len(chosen) == 1
    data, sel = chosen[0]
    assert sel["loads"] == ["bar at t = 0.25 s", "bar at t = 0.5 s"] and sel["count"] == 2
    factors = {g: f for g, f in sel["factors"].items() if f is not None}
    assert len(factors) == 6
    # three candidates are odd in x: their shares are round-off (q_k = φ_kᵀMu = 0 by symmetry; what is left is
    # the eigen solve's residual 1e-10 and the static solve's round-off on a 1575-DOF bar, far below 1e-6)
    assert sorted(factors.values())[2] <= 1e-6 and sorted(factors.values())[3] >= 0.1, factors
    motion = np.asarray(data.datasets["/interfaces/tip/motion"], dtype=float)       # (6, 2)
    for k in range(2):
        m = np.abs(motion[:, k])
        # in-plane: u_x, φ_y, φ_z vanish by the mirror symmetry to the eigen solve's accuracy (1e-8 of the mode's
        # own motion, as tests/reduction/test_participation_selection.py argues for the same bar family)
        assert m[[0, 4, 5]].max() <= 1e-8 * max(m[1], m[2], L * m[3]), m


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("loads_at = [0.25, 0.5]\n", ""), "has no loads_at"),
    (lambda s: s.replace("loads_at = [0.25, 0.5]", "loads_at = [0.25, 0.6]"), "after the end of"),
    (lambda s: s.replace("loads_at = [0.25, 0.5]", "loads_at = [0.5, 0.25]"), "increasing times"),
    (lambda s: s.replace("loads_at = [0.25, 0.5]", "loads_at = 0.5"), "increasing times"),
    (lambda s: s.replace('"variants.pf2" = { modes = { bar = "pf2" } }', '"variants.pf2" = { modes = { bar = '
                         '"em3x" } }\n"mode_sets.em3x" = { eigen = 3 }'), "no flexible body takes it"),
    (lambda s: s.split("[variants.pf2]")[0], "no variant selects modes from the measured loads"),
    (lambda s: s.replace("levels = [{dt = 0.01}, {dt = 0.005}]", "levels = [{dt = 0.01}, {dt = 0.005, variant = "
                         "\"pf2\", set = {" + PF2.replace("\n", ", ").rstrip(", ") + "}}]"), "in the reference"),
    (lambda s: s.replace('points = ["root", "tip"]', 'points = []'), "select.points"),
])
def test_bad_measured_selections_are_named_before_any_work(tmp_path, edit, message):
    with pytest.raises(InputError, match=message):
        load_study(_files(tmp_path, edit(STUDY)))


def test_measured_outside_a_study_is_named(tmp_path):
    from scenes.simulate import load_scene_with

    (tmp_path / "bar.toml").write_text(BAR)
    (tmp_path / "scene.toml").write_text(SCENE + '[mode_sets.pf]\neigen = 4\nselect = {count = 2, loads = "measured", '
                                         'points = ["tip"]}\n[bodies.bar2]\nkind = "flexible"\nbody = "bar.toml"\n'
                                         'modes = "pf"\n')
    with pytest.raises(InputError, match="a study measures in its reference run"):
        load_scene_with(str(tmp_path / "scene.toml"))


def test_negligible_load_sets_are_left_out():
    """A set whose largest force and largest moment are both at most NEGLIGIBLE_SET of the largest over the sets
    weighs nothing in the selection; one with a significant force or moment stays (each part in its own unit)."""
    from scenes.study.measured_loads import NEGLIGIBLE_SET, significant

    def ls(name, f, m):
        return {"name": name, "interfaces": {"a": [f, 0.0, 0.0, m, 0.0, 0.0]}}

    small = 0.5 * NEGLIGIBLE_SET
    kept, out = significant([ls("big", 600.0, 2.0), ls("residue", small * 600.0, small * 2.0),
                             ls("moment only", 0.0, 2.0), ls("force only", 600.0, 0.0),
                             ls("small force, moment", small * 600.0, 2.0 * 2 * NEGLIGIBLE_SET)])
    assert out == ["residue"] and [t["name"] for t in kept] == ["big", "moment only", "force only",
                                                                "small force, moment"]
    kept, out = significant([ls("f", 1.0, 0.0), ls("tiny f", small, 0.0)])     # no moments anywhere
    assert out == ["tiny f"] and len(kept) == 1
