"""scenes.run.run_scene, the one pipeline: each body file is read once per distinct use, the plan and the
reduction key the mesh alike, and the effects table is what every stage reads.

A scene of two small steel bars from one body file (hexahedra of 3 cm, 2 eigenmodes; a variant gives the
second bar 3) hinged to the ground, run for two steps of 10 ms in this process (so that reading the body
files can be counted with monkeypatch).
"""
from __future__ import annotations

import json
import textwrap
from collections import Counter

import pytest
from mpi4py import MPI

from scenes import effects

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
eigen = 2
frm = "none"
"""

SCENE = """
[scene]
t_end = 0.02
effects = ["flexibility"]

[output]
dt = 0.01
quantities = ["hinge_angles"]

[solver]
dt = 0.01

[mode_sets.em3]
eigen = 3
frm = "none"

[bodies.bar1]
kind = "flexible"
body = "bar.toml"

[bodies.bar2]
kind = "flexible"
body = "bar.toml"
position = [0.0, 0.0, 0.3]

[[joints]]
name = "root"
type = "revolute"
body1 = "ground"
body2 = "bar1"
marker2 = "root"
axis = [1.0, 0.0, 0.0]

[[joints]]
name = "mid"
type = "fixed"
body1 = "bar1"
marker1 = "tip"
body2 = "bar2"
marker2 = "root"

[[forces]]
name = "spring"
type = "constant_torque"
joint = "root"
torque = 1.0

[variants.stiff]
modes = {bar2 = "em3"}
"""

BODY_OVERRIDES = {"title": "bar (run)"}


@pytest.fixture(scope="module")
def counted_run(tmp_path_factory):
    """(SceneRun, [(path, overrides) of every load_body_file call]) of one run_scene with the variant."""
    import reduction.body_file
    from scenes.run import run_scene

    tmp = tmp_path_factory.mktemp("run")
    (tmp / "bar.toml").write_text(textwrap.dedent(BAR))
    scene = tmp / "bars.toml"
    scene.write_text(textwrap.dedent(SCENE))
    calls = []
    real = reduction.body_file.load_body_file

    def counting(path, overrides=None):
        calls.append((path, json.dumps(overrides, sort_keys=True)))
        return real(path, overrides)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reduction.body_file, "load_body_file", counting)
        run = run_scene(str(scene), str(tmp / "out"), comm=MPI.COMM_WORLD, variant="stiff", cache=str(tmp / "cache"),
                        body_overrides=BODY_OVERRIDES, plots=False)
    return run, calls


def test_each_body_file_is_read_once_per_distinct_use(counted_run):
    """Two bodies, one body file: its uses are (bar.toml, the --body-set overrides, its own [modes]) for both
    bars and (..., mode set em3) for the second bar in the variant: two reads in the whole run (scene checks,
    plan, reductions, simulation), none repeated."""
    run, calls = counted_run
    assert len(calls) == 2, calls
    assert max(Counter(calls).values()) == 1, calls
    assert all(json.loads(o)["title"] == "bar (run)" for _, o in calls)
    # the run happened with the variant: two modal data files, the second bar with 3 modes
    assert len({b.modal_data.hash for b in run.plan.bodies}) == 2
    assert run.outcome.setup.bodies["bar2"].n_modes == 3 and run.outcome.setup.bodies["bar1"].n_modes == 2
    assert run.summary["variant"] == "stiff" and run.summary["t_end"] == pytest.approx(0.02)


def test_the_plan_and_the_reduction_hash_the_mesh_alike(counted_run):
    """The plan's mesh key is the mesh hash `nomo reduce` records in the modal data file (its first 16 digits)."""
    from meshes.registry import mesh_hash
    from reduction.modal_data import read_modal_data

    run, _ = counted_run
    for b in run.plan.bodies:
        recorded = read_modal_data(b.modal_data.path).provenance()["mesh_hash"]
        assert len(recorded) == 64 and recorded.startswith(b.mesh.hash) and len(b.mesh.hash) == 16
        assert recorded == mesh_hash(b.resolved.case.mesh)[0]


def test_the_effects_table_drives_plan_and_system():
    """What the plan asks the body file for and what simulate switches on come from one table."""
    listed = ("flexibility", "geometric_stiffening")
    assert effects.flags(listed) == {"options.geometric_stiffness": True, "options.second_order": False}
    assert effects.body_terms(listed) == {"flexible": True, "geometric_stiffening": True, "second_order": False,
                                          "damping": False}
    # an effect that needs flexibility is not in force without it
    assert effects.body_terms(("structural_damping",))["damping"] is False
    assert effects.system_terms(("gravity",), (0.0, 0.0, -9.81)) == {"gravity": (0.0, 0.0, -9.81)}
    assert effects.system_terms((), (0.0, 0.0, -9.81)) == {"gravity": None}
    assert effects.EFFECTS == ("flexibility", "geometric_stiffening", "second_order", "structural_damping",
                               "gravity")
    assert {e.level for e in effects.TABLE.values()} == {effects.SCENE, effects.BODY}
