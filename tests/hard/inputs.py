"""The small inputs of the fault and limit cases: a bar body file, a one-bar scene, a rigid rod scene.

The bar: 0.4 x 0.08 x 0.05 m steel, hexahedra of 5 cm (order 1 geometry, Q2 displacements: 765 DOFs),
4 free-free eigenmodes; its modal data file is about 60 kB. The scene hinges it to the ground and turns
it with a constant torque for two 10 ms steps. The rod scene is rigid (no reduction) and long, to be
interrupted while it integrates.
"""
from __future__ import annotations

import textwrap

from tests.bar_inputs import BAR_MESH

BAR_BODY = 'title = "hard bar"\n' + BAR_MESH.replace("size = 0.025", "size = 0.05") + """
[modes]
eigen = 4
frm = "none"
"""
BAR_DOFS = 765

SCENE = """
[scene]
title = "one bar"
t_end = 0.02
effects = ["flexibility"]

[output]
dt = 0.01
quantities = ["hinge_angles"]

[solver]
dt = 0.01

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
name = "spring"
type = "constant_torque"
joint = "root"
torque = 1.0
"""

# A rigid rod on a hinge driven by a torque for 10⁵ steps: seconds of integration to interrupt.
ROD = """
[scene]
title = "rod"
t_end = 100.0
effects = []

[output]
dt = 0.01
quantities = ["hinge_angles"]

[solver]
dt = 0.001

[bodies.rod]
kind = "rigid"
mass = 2.0
com = [0.5, 0.0, 0.0]
inertia = [1e-3, 0.1667, 0.1667]
markers = {hinge = [0.0, 0.0, 0.0], tip = [1.0, 0.0, 0.0]}

[[joints]]
name = "hinge"
type = "revolute"
body1 = "ground"
body2 = "rod"
marker2 = "hinge"
axis = [0.0, 0.0, 1.0]

[[forces]]
name = "spring"
type = "constant_torque"
joint = "hinge"
torque = 0.5
"""


def write_bar(folder, body: str = BAR_BODY) -> str:
    path = folder / "bar.toml"
    path.write_text(textwrap.dedent(body))
    return str(path)


def write_scene(folder, scene: str = SCENE, name: str = "scene.toml") -> str:
    """The scene (and the bar body file it names) in ``folder``."""
    write_bar(folder)
    path = folder / name
    path.write_text(textwrap.dedent(scene))
    return str(path)

# The bar as a linear static case (clamped root, 100 N at the tip).
BAR_CASE = 'title = "hard bar case"\n' + BAR_MESH.replace("size = 0.025", "size = 0.05") + """
[[supports]]
interface = "root"
kind = "dirichlet"

[[loads]]
interface = "tip"
force = [0.0, 100.0, 0.0]

[analysis]
type = "linear_static"
"""


def write_case(folder, text: str = BAR_CASE) -> str:
    path = folder / "case.toml"
    path.write_text(textwrap.dedent(text))
    return str(path)
