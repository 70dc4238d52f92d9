"""Scene files: the library scenes load, and every input error names the input, the value and the fix."""
from __future__ import annotations

import os
import textwrap

import pytest

from core.errors import InputError
from scenes.library import names, path_for
from scenes.scene import load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PANEL = os.path.join(ROOT, "examples", "bodies", "panel.toml")
YOKE = os.path.join(ROOT, "examples", "bodies", "yoke.toml")

BASE = f"""
[scene]
t_end = 10.0
effects = ["flexibility"]

[mode_sets.em8]
eigen = 8
frm = "none"

[bodies.yoke]
kind = "flexible"
body = "{YOKE}"

[bodies.panel1]
kind = "flexible"
body = "{PANEL}"
modes = "em8"

[bodies.hub]
kind = "rigid"
mass = 2.0
inertia = [0.1, 0.1, 0.1]
markers = {{a = [0.0, 0.0, 0.0]}}

[[joints]]
name = "root"
type = "revolute"
body1 = "ground"
body2 = "yoke"
marker2 = "root_a"
axis = [1, 0, 0]

[[joints]]
name = "h1"
type = "revolute"
body1 = "yoke"
marker1 = "tip_a"
body2 = "panel1"
marker2 = "hinge_y0_a"
axis = [1, 0, 0]
"""


def scene(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return load_scene(str(p))


def error(tmp_path, text) -> str:
    with pytest.raises(InputError) as exc:
        scene(tmp_path, text)
    return str(exc.value)


def test_library_scenes_load():
    assert {"solar_array_deployment", "antiroll_bar_lc4"} <= set(names())
    s = load_scene(path_for("solar_array_deployment"))
    assert list(s.bodies) == ["yoke"] + [f"panel{k}" for k in range(1, 7)]
    assert s.t_end == 500.0
    assert set(s.variants) == {"yoke15_panel8", "yoke19_panel8", "yoke5frm_panel8", "yoke5frm_panel5frm"}
    motor = next(f for f in s.forces if f.type == "motor")
    assert motor.params["start"] == 250.0 and motor.params["joint"] == "root"
    assert sum(f.type == "latch" for f in s.forces) == 7
    assert sum(f.type == "cable_loop" for f in s.forces) == 6
    assert s.output["markers"][0] == {"body": "panel6", "marker": "centre", "quantities": ("ex", "ery")}
    v = s.with_variant("yoke5frm_panel5frm")
    assert v.bodies["yoke"].modes == "em5_frm" and v.bodies["panel4"].modes == "em5_frm13"
    bar = load_scene(path_for("antiroll_bar_lc4"))
    assert {j.marker2: j.components for j in bar.joints} == {"p1": ("x",), "p7": ("x", "y", "z"),
                                                             "p14": ("x", "z")}
    assert bar.forces[0].params["time"] == {"type": "sine", "frequency_hz": 1.0, "phase_deg": 0.0}


def test_base_scene_loads(tmp_path):
    s = scene(tmp_path, BASE)
    assert s.bodies["yoke"].interfaces == ("root_a", "root_b", "tip_a", "tip_b")
    assert s.bodies["panel1"].effects == ("flexibility",)


def test_unknown_body_in_joint(tmp_path):
    msg = error(tmp_path, BASE.replace('body2 = "panel1"', 'body2 = "panel7"'))
    assert "joint 'h1' marker2 names body 'panel7', which is not defined" in msg
    assert "bodies: yoke, panel1, hub, or \"ground\"" in msg


def test_marker_not_an_interface(tmp_path):
    msg = error(tmp_path, BASE.replace('marker1 = "tip_a"', 'marker1 = "pulley_y0"'))
    assert "marker 'pulley_y0', which is not an interface of body 'yoke'" in msg
    assert "root_a, root_b, tip_a, tip_b" in msg and "yoke.toml" in msg


def test_mode_set_not_defined(tmp_path):
    msg = error(tmp_path, BASE.replace('modes = "em8"', 'modes = "em9"'))
    assert "bodies.panel1.modes = 'em9' is not a mode set" in msg and "mode sets: em8" in msg


def test_mode_set_that_does_not_fit_the_body(tmp_path):
    msg = error(tmp_path, BASE.replace('frm = "none"', 'frm = ["root_a"]'))
    assert "mode set 'em8'" in msg and "body 'panel1'" in msg and "root_a" in msg


def test_variant_errors(tmp_path):
    msg = error(tmp_path, BASE + '[variants.v1]\nmodes = {"panel*" = "em15"}\n')
    assert "variant 'v1'" in msg and "'em15', which is not defined" in msg
    msg = error(tmp_path, BASE + '[variants.v1]\nmodes = {"wing*" = "em8"}\n')
    assert "'wing*', which matches no flexible body" in msg
    s = scene(tmp_path, BASE + '[variants.v1]\nmodes = {"panel*" = "em8", yoke = "default"}\n')
    with pytest.raises(InputError, match="variant 'v2' is not defined \\(variants: v1\\)"):
        s.with_variant("v2")


def test_effect_the_body_file_does_not_support(tmp_path):
    msg = error(tmp_path, BASE.replace('effects = ["flexibility"]', 'effects = ["flexibility", "geometric_stiffening"]'))
    assert "effect 'geometric_stiffening' on bodies.yoke" in msg and "does not ask for geometric stiffness" in msg
    assert "geometric_stiffness = true" in msg
    msg = error(tmp_path, BASE.replace('effects = ["flexibility"]', 'effects = ["flexibility", "second_order"]'))
    assert "effect 'second_order'" in msg and "second_order = true" in msg
    msg = error(tmp_path, BASE.replace('effects = ["flexibility"]', 'effects = ["flexibility", "structural_damping"]'))
    assert "defines no damping" in msg
    msg = error(tmp_path, BASE.replace('effects = ["flexibility"]', 'effects = ["gravity"]'))
    assert "no gravity vector" in msg
    ok = BASE.replace('effects = ["flexibility"]', 'effects = ["flexibility", "geometric_stiffening"]')
    ok = ok.replace(f'body = "{YOKE}"', f'body = "{YOKE}"\nset = {{"options.geometric_stiffness" = true}}')
    ok = ok.replace('modes = "em8"', 'modes = "em8"\nset = {"options.geometric_stiffness" = true}')
    assert scene(tmp_path, ok).bodies["yoke"].effects == ("flexibility", "geometric_stiffening")


def test_unknown_keys(tmp_path):
    assert "unknown key 'tend' in [scene]" in error(tmp_path, BASE.replace("t_end = 10.0", "t_end = 10.0\ntend = 5"))
    assert "unknown key 'colour'" in error(tmp_path, BASE.replace('mass = 2.0', 'mass = 2.0\ncolour = "red"'))
    assert "unknown key 'stiffnes'" in error(tmp_path, BASE + '[[forces]]\ntype = "latch"\njoint = "h1"\n'
                                                              'angle_deg = 180.0\nstiffnes = 1.0\n')
    assert "unknown key 'joint'" in error(tmp_path, BASE + "[[joint]]\n")
    assert "'flexiblity', which is not an effect" in error(
        tmp_path, BASE.replace('effects = ["flexibility"]', 'effects = ["flexiblity"]'))


def test_bad_numbers(tmp_path):
    assert "scene.t_end = -1.0: must be positive" in error(tmp_path, BASE.replace("t_end = 10.0", "t_end = -1.0"))
    assert "bodies.hub.mass = 'two': must be a finite number" in error(tmp_path, BASE.replace("mass = 2.0",
                                                                                            'mass = "two"'))
    assert "triangle inequality" in error(tmp_path, BASE.replace("[0.1, 0.1, 0.1]", "[0.1, 0.1, 1.0]"))
    assert "must not be the zero vector" in error(tmp_path, BASE.replace("axis = [1, 0, 0]", "axis = [0, 0, 0]", 1))
    msg = error(tmp_path, BASE + '[[forces]]\ntype = "motor"\njoint = "root"\nstart = -20.0\n'
                                 'profile = {type = "smooth_step", duration = 5.0, angle_deg = 90.0}\n')
    assert "start = -20.0: must not be negative" in msg
    msg = error(tmp_path, BASE + '[[forces]]\ntype = "cable_loop"\nstiffness = -1.0\n'
                                 'strands = [["yoke.tip_b", "panel1.pulley_y0"]]\n')
    assert "stiffness = -1.0: must be positive" in msg


def test_joint_and_force_checks(tmp_path):
    assert "a spherical joint has no axis" in error(tmp_path, BASE.replace('type = "revolute"', 'type = "spherical"', 1))
    assert "needs axis" in error(tmp_path, BASE.replace("axis = [1, 0, 0]\n", "", 1))
    assert "type = 'hinge'" in error(tmp_path, BASE.replace('type = "revolute"', 'type = "hinge"', 1))
    msg = error(tmp_path, BASE + '[[forces]]\ntype = "constant_torque"\njoint = "h9"\ntorque = 1.0\n')
    assert "names joint 'h9', which is not defined (joints: root, h1)" in msg
    msg = error(tmp_path, BASE + '[[forces]]\ntype = "cable_loop"\nstiffness = 1e5\n'
                                 'strands = [["hub.a", "panel1.pulley_y0"]]\n')
    assert "share no joint" in msg
    msg = error(tmp_path, BASE + '[[forces]]\ntype = "cable_loop"\nstiffness = 1e5\n'
                                 'strands = [["yoke.pulley", "panel1.pulley_y0"]]\n')
    assert "marker 'pulley', which is not an interface of body 'yoke'" in msg


def test_hinge_cable_loop_and_latch_checks(tmp_path):
    loop = '[[forces]]\ntype = "cable_loop"\nstiffness = 1e5\npretension = 100.0\n'
    s = scene(tmp_path, BASE + loop + 'hinges = ["root", "h1"]\nradii = [0.1, 0.05]\n')
    assert s.forces[-1].params["hinges"] == ("root", "h1") and s.forces[-1].params["radii"] == (0.1, 0.05)
    assert "give either hinges" in error(tmp_path, BASE + loop)
    assert "give either hinges" in error(tmp_path, BASE + loop + 'hinges = ["root", "h1"]\nradii = [0.1, 0.05]\n'
                                         'strands = [["yoke.tip_b", "panel1.pulley_y0"]]\n')
    assert "radii = [0.1]: give the two pulley radii" in error(tmp_path, BASE + loop + 'hinges = ["root", "h1"]\n'
                                                               'radii = [0.1]\n')
    assert "radii = [0.1, -1.0]" in error(tmp_path, BASE + loop + 'hinges = ["root", "h1"]\nradii = [0.1, -1.0]\n')
    assert "hinges names joint 'h7', which is not defined (joints: root, h1)" in error(
        tmp_path, BASE + loop + 'hinges = ["root", "h7"]\nradii = [0.1, 0.05]\n')
    assert "hinge 'h1' is a spherical joint; the pulleys sit on revolute joints" in error(
        tmp_path, BASE.replace('type = "revolute"\nbody1 = "yoke"', 'type = "spherical"\nbody1 = "yoke"').replace(
            'axis = [1, 0, 0]\n', '', 2).replace('marker2 = "root_a"\n', 'marker2 = "root_a"\naxis = [1, 0, 0]\n')
        + loop + 'hinges = ["root", "h1"]\nradii = [0.1, 0.05]\n')
    assert "share no body; a loop runs along the body between two neighbouring hinges" in error(
        tmp_path, BASE + loop + 'hinges = ["root", "root"]\nradii = [0.1, 0.05]\n')
    assert "radii belong to a loop over hinge pulleys" in error(
        tmp_path, BASE + loop + 'strands = [["yoke.tip_b", "panel1.pulley_y0"]]\nradii = [0.1, 0.05]\n')
    latch = '[[forces]]\ntype = "latch"\njoint = "h1"\nangle_deg = 180.0\nstiffness = 1e4\n'
    assert scene(tmp_path, BASE + latch + "capture_deg = 0.5\n").forces[-1].params["capture_deg"] == 0.5
    assert "capture_deg = -0.5: must not be negative" in error(tmp_path, BASE + latch + "capture_deg = -0.5\n")


def test_two_seat_hinge_pin(tmp_path):
    pinned = BASE.replace('marker2 = "hinge_y0_a"\naxis = [1, 0, 0]', 'marker2 = "hinge_y0_a"\naxis = [1, 0, 0]\n'
                          'pin = ["tip_b", "hinge_y0_b"]')
    assert scene(tmp_path, pinned).joints[1].pin == ("tip_b", "hinge_y0_b")
    assert "pin (a second hinge seat) applies to revolute joints" in error(
        tmp_path, BASE + '[[joints]]\nname = "s"\ntype = "spherical"\nbody1 = "yoke"\nmarker1 = "tip_b"\n'
                         'body2 = "panel1"\nmarker2 = "hinge_y0_b"\npin = ["tip_a", "hinge_y0_a"]\n')
    assert "pin = ['tip_b']: give the second seat's markers" in error(tmp_path, pinned.replace(
        'pin = ["tip_b", "hinge_y0_b"]', 'pin = ["tip_b"]'))
    assert "pin marker2 names marker 'seat_c', which is not an interface of body 'panel1'" in error(
        tmp_path, pinned.replace('"hinge_y0_b"]', '"seat_c"]'))
    assert "the second seat needs its own marker on panel1 (not 'hinge_y0_a'" in error(
        tmp_path, pinned.replace('"hinge_y0_b"]', '"hinge_y0_a"]'))


def test_solver_table_checks(tmp_path):
    s = scene(tmp_path, BASE + "[solver]\ndt = 0.001\n[output]\ndt = 0.01\n")
    assert s.solver == {"dt": 0.001, "rho_inf": 0.9, "tol": 1e-8, "output_every": 10, "local_error_tol": None,
                        "dt_min": None, "dt_max": None}
    assert "solver.dt = 0.02 s is longer than output.dt = 0.01 s" in error(
        tmp_path, BASE + "[solver]\ndt = 0.02\n[output]\ndt = 0.01\n")
    assert "solver.rho_inf = 1.5: must lie in [0, 1]" in error(tmp_path, BASE + "[solver]\nrho_inf = 1.5\n")
    assert "unknown key 'steps' in [solver]" in error(tmp_path, BASE + "[solver]\nsteps = 5\n")


def test_solver_error_control_keys(tmp_path):
    """local_error_tol switches the error-controlled steps on, with the floor dt/1000 and the ceiling output.dt;
    bad values are named with the fix before any work."""
    s = scene(tmp_path, BASE + "[solver]\ndt = 0.001\nlocal_error_tol = 1e-3\n[output]\ndt = 0.01\n")
    assert s.solver["local_error_tol"] == 1e-3
    assert s.solver["dt_min"] == 1e-6 and s.solver["dt_max"] == 0.01
    out = BASE + "[output]\ndt = 0.01\n[solver]\ndt = 0.001\n"
    assert "solver.local_error_tol = 2.0: the scaled local error tolerance must be below 1" in error(
        tmp_path, out + "local_error_tol = 2.0\n")
    assert "solver.local_error_tol" in error(tmp_path, out + "local_error_tol = -1e-3\n")
    assert "solver.dt_max = 0.02 s is longer than output.dt = 0.01 s" in error(
        tmp_path, out + "local_error_tol = 1e-3\ndt_max = 0.02\n")
    assert "solver.dt = 0.001 s (the first step) must lie in [dt_min, dt_max]" in error(
        tmp_path, out + "local_error_tol = 1e-3\ndt_min = 0.002\n")
    assert "solver.dt_min is given without solver.local_error_tol" in error(tmp_path, out + "dt_min = 1e-5\n")


def test_missing_body_file(tmp_path):
    msg = error(tmp_path, BASE.replace(f'body = "{PANEL}"', 'body = "bodies/panel.toml"'))
    assert "bodies.panel1.body = 'bodies/panel.toml' does not exist" in msg


def test_joint_table_and_spherical_components(tmp_path):
    assert "[[joints]] #1 must be a table" in error(tmp_path, "joints = [1]\n" + BASE.split("[[joints]]")[0])
    extra = ('[[joints]]\nname = "s"\ntype = "spherical"\nbody1 = "ground"\nbody2 = "panel1"\n'
             'marker2 = "centre"\ncomponents = ["x", "z"]\n')
    s = scene(tmp_path, BASE + extra)
    assert s.joints[-1].components == ("x", "z") and s.joints[-1].marker1 is None
    assert "components = ['w']" in error(tmp_path, BASE + extra.replace('["x", "z"]', '["w"]'))
    assert "components applies to spherical joints" in error(
        tmp_path, BASE.replace('axis = [1, 0, 0]', 'axis = [1, 0, 0]\ncomponents = ["x"]', 1))
