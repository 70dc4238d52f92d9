"""Scene files (TOML): bodies, joints, force elements, outputs and the effects a simulation calls for.

``load_scene(path) -> Scene`` reads and checks a scene before anything is meshed or reduced. Flexible
bodies name a body file (reduction/body_file.py); their interfaces are read from it, without any
reduction, so that every joint marker and cable attachment is checked here. The schema, key by key,
is docs/scenes.md. Errors name the file, the value and the fix (core.errors.InputError).
"""
from __future__ import annotations

import dataclasses
import fnmatch
import json
import math
import os
from dataclasses import dataclass, field

from core.errors import InputError
from core.input_checks import known_keys as _known
from core.input_checks import number as _number
from core.input_checks import read_toml
from scenes import effects as _effects
from scenes.effects import BODY_EFFECTS, EFFECTS

SCENE_SCHEMA_VERSION = 1
JOINT_TYPES = ("revolute", "spherical", "fixed", "prismatic")
AXIS_JOINTS = ("revolute", "prismatic")
FORCE_TYPES = ("spring_damper", "torsion_spring", "constant_torque", "cable_loop", "motor", "latch", "point_force")
PROFILES = ("smooth_step", "ramp")
OUTPUT_QUANTITIES = ("hinge_angles", "cable_forces", "latch_times", "joint_forces", "modal_coordinates", "stresses",
                     "interface_loads")
# x..rz: the marker's motion in the inertial frame (displacement from t = 0 and rotation vector of
# Q Q₀ᵀ); ex..erz: its elastic motion in the body frame (U q, Θ q: the paper's "flexible displacements")
MARKER_QUANTITIES = ("x", "y", "z", "rx", "ry", "rz", "ex", "ey", "ez", "erx", "ery", "erz")
GROUND = "ground"
DEFAULT_MODES = "default"       # the body file's [modes] as written

TOP_KEYS = ("scene", "output", "solver", "ground", "bodies", "mode_sets", "joints", "forces",
            "variants")
SOLVER_KEYS = ("dt", "rho_inf", "tol", "local_error_tol", "dt_min", "dt_max")
SCENE_KEYS = ("title", "t_end", "effects", "gravity")
OUTPUT_KEYS = ("dt", "quantities", "markers")
RIGID_KEYS = ("kind", "mass", "com", "inertia", "markers", "position", "orientation")
FLEX_KEYS = ("kind", "body", "modes", "set", "effects", "position", "orientation")
JOINT_KEYS = ("name", "type", "body1", "marker1", "body2", "marker2", "axis", "components", "pin")
COMPONENTS = ("x", "y", "z")
TIME_FUNCTIONS = ("constant", "sine") + PROFILES   # a profile: the force rises 0 -> 1 over duration, then holds
FORCE_KEYS = {
    "spring_damper": ("name", "type", "body1", "marker1", "body2", "marker2", "stiffness", "damping", "length"),
    "torsion_spring": ("name", "type", "joint", "stiffness", "damping", "angle0_deg"),
    "constant_torque": ("name", "type", "joint", "torque"),
    "cable_loop": ("name", "type", "strands", "hinges", "radii", "pretension", "stiffness", "damping"),
    "motor": ("name", "type", "joint", "start", "profile"),
    "latch": ("name", "type", "joint", "angle_deg", "stiffness", "damping", "capture_deg"),
    "point_force": ("name", "type", "body", "marker", "force", "time"),
}
PROFILE_KEYS = ("type", "duration", "angle_deg")
VARIANT_KEYS = ("description", "modes")


@dataclass(frozen=True)
class Placement:
    """Where a body starts: its frame's origin (m) and orientation (body axes -> inertial axes) at t = 0."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)     # m, body frame origin in the inertial frame
    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))  # body -> inertial


@dataclass(frozen=True)
class RigidBody:
    """A rigid body of the scene: mass, centre of mass, inertia about it, markers, placement."""

    name: str
    mass: float                                  # kg
    com: tuple[float, float, float]              # m, in the body frame
    inertia: tuple[tuple[float, ...], ...]       # kg m², about the centre of mass, body axes (3 x 3)
    markers: dict                                # name -> (x, y, z) m in the body frame
    placement: Placement
    kind: str = "rigid"

    @property
    def interfaces(self) -> tuple[str, ...]:
        """The names of its markers (where joints and force elements attach)."""
        return tuple(self.markers)


@dataclass(frozen=True)
class FlexibleBody:
    """A flexible body of the scene: its body file, mode set, overrides, effects and placement.

    ``resolved`` holds the body file as read (once) for each mode set the body can take.
    """

    name: str
    body_file: str                 # absolute path
    body_file_arg: str             # as written in the scene (for messages and tables)
    modes: str                     # mode set name (DEFAULT_MODES: the body file's [modes])
    overrides: dict                # scene-level body-file overrides (`set`), {dotted.key: value}
    effects: tuple[str, ...]       # body-level effects in force (after the scene list and the body's own)
    placement: Placement
    interfaces: tuple[str, ...]
    kind: str = "flexible"
    # mode set name -> the BodyFile as this body uses it (its overrides and that mode set applied), for
    # DEFAULT_MODES and every mode set the body can take (its own and each variant's): read once per run
    resolved: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def resolved_file(self):
        """The BodyFile of this body with its mode set: its file read once, its overrides applied."""
        return self.resolved[self.modes]


@dataclass(frozen=True)
class Joint:
    """A joint between two bodies (or a body and the ground) at their markers."""

    name: str
    type: str
    body1: str
    marker1: str | None            # None on the ground side: the ground point is where marker2 starts
    body2: str
    marker2: str | None
    axis: tuple[float, float, float] | None    # unit vector in the inertial frame at t = 0
    components: tuple[str, ...] = ("x", "y", "z")   # spherical: the inertial translation components held
    pin: tuple | None = None       # revolute: (marker on body1 or None on the ground, marker on body2) of a second seat


@dataclass(frozen=True)
class Force:
    """A force element (spring-damper, torsion spring, cable loop, motor, latch, point force)."""

    name: str
    type: str
    params: dict                   # the checked keys of the table (numbers as float)


@dataclass(frozen=True)
class Variant:
    """A model variant: the mode set each flexible body takes in it."""

    name: str
    description: str
    modes: dict                    # body name -> mode set name (patterns expanded)


@dataclass(frozen=True)
class Scene:
    """A checked scene file: bodies, joints, force elements, effects, outputs, solver and variants."""

    source: str
    title: str
    t_end: float
    output: dict
    gravity: tuple[float, float, float] | None
    effects: tuple[str, ...]
    bodies: dict
    mode_sets: dict                # name -> [modes] table that replaces the body file's
    joints: tuple[Joint, ...]
    forces: tuple[Force, ...]
    variants: dict
    text: str = field(default="", repr=False)
    solver: dict = field(default_factory=dict)     # dt (s), rho_inf, tol, local_error_tol, dt_min, dt_max
    ground_markers: dict = field(default_factory=dict)   # name -> (x, y, z) m, inertial

    def with_variant(self, name: str | None) -> "Scene":
        """The scene with variant ``name``'s mode sets put on its bodies (None: as written)."""
        if name is None:
            return self
        if name not in self.variants:
            raise InputError(f"{self.source}: variant '{name}' is not defined (variants: {_names(self.variants)})")
        bodies = dict(self.bodies)
        for body, ms in self.variants[name].modes.items():
            bodies[body] = dataclasses.replace(bodies[body], modes=ms)
        return dataclasses.replace(self, bodies=bodies)


# ---------------------------------------------------------------------------------------------- helpers

def _names(d) -> str:
    return ", ".join(d) if d else "none"


def _vec3(src, where, value) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise InputError(f"{src}: {where} = {value!r}: must be a list of 3 numbers, e.g. [0.0, 0.0, 1.0]")
    return tuple(_number(src, f"{where}[{i}]", v) for i, v in enumerate(value))


def _unit(src, where, value) -> tuple[float, float, float]:
    v = _vec3(src, where, value)
    n = math.sqrt(sum(c * c for c in v))
    if n == 0.0:
        raise InputError(f"{src}: {where} = {value!r}: a direction must not be the zero vector")
    return tuple(c / n for c in v)


def _str(src, where, value) -> str:
    if not isinstance(value, str) or not value:
        raise InputError(f"{src}: {where} = {value!r}: must be a non-empty string")
    return value


def _rotation_axis_angle(axis, angle):
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return ((c + x * x * C, x * y * C - z * s, x * z * C + y * s),
            (y * x * C + z * s, c + y * y * C, y * z * C - x * s),
            (z * x * C - y * s, z * y * C + x * s, c + z * z * C))


def _placement(src, where, t) -> Placement:
    pos = _vec3(src, f"{where}.position", t["position"]) if "position" in t else (0.0, 0.0, 0.0)
    o = t.get("orientation")
    if o is None:
        return Placement(pos)
    if isinstance(o, dict):
        _known(src, o, ("axis", "angle_deg"), f"{where}.orientation")
        if "axis" not in o or "angle_deg" not in o:
            raise InputError(f"{src}: {where}.orientation needs axis and angle_deg, e.g. "
                             "{axis = [1, 0, 0], angle_deg = 180}")
        R = _rotation_axis_angle(_unit(src, f"{where}.orientation.axis", o["axis"]),
                                 math.radians(_number(src, f"{where}.orientation.angle_deg", o["angle_deg"])))
        return Placement(pos, R)
    if isinstance(o, list) and len(o) == 3:
        R = tuple(_vec3(src, f"{where}.orientation[{i}]", row) for i, row in enumerate(o))
        err = max(abs(sum(R[k][i] * R[k][j] for k in range(3)) - (i == j)) for i in range(3) for j in range(3))
        det = (R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1]) - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
               + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0]))
        if err > 1e-9 or det < 0:
            raise InputError(f"{src}: {where}.orientation is not a rotation matrix (max |RᵀR − I| = {err:.2e}, "
                             f"det = {det:.3f}); give an orthonormal matrix with det = +1 or {{axis, angle_deg}}")
        return Placement(pos, R)
    raise InputError(f"{src}: {where}.orientation = {o!r}: give {{axis = [x, y, z], angle_deg = A}} or a 3 x 3 "
                     "rotation matrix (body axes -> inertial axes)")


# ---------------------------------------------------------------------------------------------- parsing

def load_scene(path: str, body_overrides: dict | None = None) -> Scene:
    """Read and check the scene file ``path`` (body files it names are read, not reduced).

    ``body_overrides`` ({body-file key: value}) are added to every flexible body's own overrides.
    """
    raw, text = read_toml(path, "scene file")
    return parse_scene(raw, source=path, text=text, body_overrides=body_overrides)


class BodyFiles:
    """The body files of one scene, each read once per distinct use: (file, overrides, mode set).

    Six panels from one body file with the same overrides and mode set share one BodyFile.
    """

    def __init__(self):
        self._loaded: dict = {}

    def get(self, path: str, overrides: dict):
        """The BodyFile at ``path`` with ``overrides`` ({dotted.key: value}) applied, read on first use."""
        from reduction.body_file import load_body_file

        key = (path, json.dumps(overrides, sort_keys=True, default=str))
        if key not in self._loaded:
            self._loaded[key] = load_body_file(path, dict(overrides))
        return self._loaded[key]


def parse_scene(raw: dict, source: str = "scene", text: str = "", body_overrides: dict | None = None) -> Scene:
    """Check the parsed TOML tables ``raw`` of a scene file and build its Scene (``source`` names it in errors).

    Every body file is read once per distinct use (file, overrides, mode set); the flexible bodies carry
    what was read (FlexibleBody.resolved), so the plan and simulate read no body file again.
    ``body_overrides`` are added to every flexible body's own overrides (``set``).
    """
    src = os.path.basename(source)
    base = os.path.dirname(os.path.abspath(source))
    _known(src, raw, TOP_KEYS, "the top level")

    sc = raw.get("scene")
    if sc is None:
        raise InputError(f"{src}: missing [scene] table: give at least t_end = <seconds>")
    _known(src, sc, SCENE_KEYS, "[scene]")
    if "t_end" not in sc:
        raise InputError(f"{src}: [scene] needs t_end, the simulated time in s (e.g. t_end = 500.0)")
    t_end = _number(src, "scene.t_end", sc["t_end"], positive=True)
    title = str(sc.get("title", os.path.splitext(src)[0]))

    effects = sc.get("effects", [])
    if not isinstance(effects, list) or not all(isinstance(e, str) for e in effects):
        raise InputError(f"{src}: scene.effects = {effects!r}: must be a list of names ({', '.join(EFFECTS)})")
    for e in effects:
        if e not in EFFECTS:
            raise InputError(f"{src}: scene.effects names '{e}', which is not an effect nomo knows "
                             f"(effects: {', '.join(EFFECTS)})")
    if len(set(effects)) != len(effects):
        raise InputError(f"{src}: effects = {effects}: an effect is listed twice")
    effects = tuple(effects)

    gravity = _vec3(src, "scene.gravity", sc["gravity"]) if "gravity" in sc else None
    _effects.check_scene(src, effects, gravity)

    mode_sets = raw.get("mode_sets", {})
    _known(src, mode_sets, tuple(mode_sets), "[mode_sets]")
    for name, ms in mode_sets.items():
        if not isinstance(ms, dict):
            raise InputError(f"{src}: [mode_sets.{name}] must be a table that replaces a body file's [modes], "
                             "e.g. eigen = 15, frm = \"none\"")
        if name == DEFAULT_MODES:
            raise InputError(f"{src}: [mode_sets.{DEFAULT_MODES}]: '{DEFAULT_MODES}' means the body file's own "
                             "[modes]; give the mode set another name")
    mode_sets = {name: _scene_relative_selection(ms, base) for name, ms in mode_sets.items()}

    ground = raw.get("ground", {})
    _known(src, ground, ("markers",), "[ground]")
    ground_markers = _markers(src, "ground.markers", ground.get("markers", {}))

    bodies_raw = raw.get("bodies")
    if not bodies_raw:
        raise InputError(f"{src}: no [bodies.NAME] tables: a scene needs at least one body")
    if not isinstance(bodies_raw, dict):
        raise InputError(f"{src}: bodies must be tables [bodies.NAME]")
    bodies = {}
    files = BodyFiles()
    for name, t in bodies_raw.items():
        if name == GROUND:
            raise InputError(f"{src}: [bodies.{GROUND}]: '{GROUND}' is the fixed inertial frame; give its markers "
                             "under [ground.markers] and name the body something else")
        if not isinstance(t, dict):
            raise InputError(f"{src}: [bodies.{name}] must be a table with kind = \"rigid\" or \"flexible\"")
        kind = t.get("kind")
        if kind == "rigid":
            bodies[name] = _rigid(src, name, t)
        elif kind == "flexible":
            bodies[name] = _flexible(src, base, name, t, effects, mode_sets, files, body_overrides or {})
        else:
            raise InputError(f"{src}: bodies.{name}.kind = {kind!r}: must be \"rigid\" (mass, com, inertia, markers) "
                             "or \"flexible\" (body = \"BODY.toml\", modes = \"...\")")

    joints = _joints(src, raw.get("joints", []), bodies, ground_markers)
    forces = _forces(src, raw.get("forces", []), bodies, ground_markers, joints, t_end)
    variants = _variants(src, raw.get("variants", {}), bodies, mode_sets)
    output = _output(src, raw.get("output", {}), bodies, t_end)
    solver = _solver(src, raw.get("solver", {}), output, t_end)
    bodies = _check_mode_sets(src, bodies, mode_sets, variants, files)
    return Scene(source, title, t_end, output, gravity, effects, bodies, dict(mode_sets), joints, forces, variants,
                 text, solver, ground_markers)


def _solver(src, t, output, t_end) -> dict:
    """[solver]: the integrator's step dt (default: output.dt), ρ∞ (0.9), Newton tolerance (1e-8) and, for
    error-controlled steps, local_error_tol with the floor dt_min (dt/1000) and ceiling dt_max (output.dt)."""
    _known(src, t, SOLVER_KEYS, "[solver]")
    dt = _number(src, "solver.dt", t.get("dt", output["dt"]), positive=True)
    if dt > output["dt"] * (1 + 1e-9):
        raise InputError(f"{src}: solver.dt = {dt} s is longer than output.dt = {output['dt']} s; the outputs are "
                         "taken at steps: make solver.dt <= output.dt")
    ratio = output["dt"] / dt
    if abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise InputError(f"{src}: output.dt = {output['dt']} s is not a whole multiple of solver.dt = {dt} s; "
                         f"e.g. solver.dt = {output['dt'] / math.ceil(ratio):g}")
    rho = _number(src, "solver.rho_inf", t.get("rho_inf", 0.9))
    if not 0.0 <= rho <= 1.0:
        raise InputError(f"{src}: solver.rho_inf = {rho}: must lie in [0, 1] (1: no numerical damping, 0.9: "
                         "mild damping of unresolved modes)")
    tol = _number(src, "solver.tol", t.get("tol", 1e-8), positive=True)
    out = {"dt": dt, "rho_inf": rho, "tol": tol, "output_every": int(round(ratio)),
           "local_error_tol": None, "dt_min": None, "dt_max": None}
    if "local_error_tol" not in t:
        for key in ("dt_min", "dt_max"):
            if key in t:
                raise InputError(f"{src}: solver.{key} is given without solver.local_error_tol: the step is "
                                 "fixed at solver.dt; add local_error_tol (e.g. 1e-4) for error-controlled steps "
                                 f"or remove {key}")
        return out
    # error-controlled steps (multibody/step_control.py): dt is the first step, the outputs land on output.dt
    let = _number(src, "solver.local_error_tol", t["local_error_tol"], positive=True)
    if not let < 1.0:
        raise InputError(f"{src}: solver.local_error_tol = {let}: the scaled local error tolerance must be below 1 "
                         "(e.g. 1e-4; smaller is more accurate and takes more steps)")
    dt_max = _number(src, "solver.dt_max", t.get("dt_max", output["dt"]), positive=True)
    dt_min = _number(src, "solver.dt_min", t.get("dt_min", dt * 1e-3), positive=True)
    if dt_max > output["dt"] * (1 + 1e-9):
        raise InputError(f"{src}: solver.dt_max = {dt_max} s is longer than output.dt = {output['dt']} s; the "
                         "steps land on the output times: make dt_max <= output.dt")
    if not dt_min <= dt <= dt_max:
        raise InputError(f"{src}: solver.dt = {dt} s (the first step) must lie in [dt_min, dt_max] = "
                         f"[{dt_min:g}, {dt_max:g}] s: change dt, dt_min or dt_max")
    out.update(local_error_tol=let, dt_min=dt_min, dt_max=dt_max)
    return out


def _markers(src, where, t) -> dict:
    if not isinstance(t, dict):
        raise InputError(f"{src}: {where} must be a table of name = [x, y, z] (m)")
    return {n: _vec3(src, f"{where}.{n}", v) for n, v in t.items()}


def _rigid(src, name, t) -> RigidBody:
    where = f"bodies.{name}"
    _known(src, t, RIGID_KEYS, f"[{where}] (kind = \"rigid\")")
    if "mass" not in t:
        raise InputError(f"{src}: [{where}] (rigid) needs mass in kg")
    mass = _number(src, f"{where}.mass", t["mass"], positive=True)
    com = _vec3(src, f"{where}.com", t["com"]) if "com" in t else (0.0, 0.0, 0.0)
    J = t.get("inertia")
    if J is None:
        raise InputError(f"{src}: [{where}] (rigid) needs inertia = [Jxx, Jyy, Jzz] or a 3 x 3 matrix "
                         "(kg m², about the centre of mass)")
    if isinstance(J, list) and len(J) == 3 and all(not isinstance(v, list) for v in J):
        d = _vec3(src, f"{where}.inertia", J)
        J = ((d[0], 0.0, 0.0), (0.0, d[1], 0.0), (0.0, 0.0, d[2]))
    elif isinstance(J, list) and len(J) == 3:
        J = tuple(_vec3(src, f"{where}.inertia[{i}]", r) for i, r in enumerate(J))
        if max(abs(J[i][j] - J[j][i]) for i in range(3) for j in range(3)) > 1e-12 * max(1.0, abs(J[0][0])):
            raise InputError(f"{src}: {where}.inertia is not symmetric; give a symmetric 3 x 3 matrix")
    else:
        raise InputError(f"{src}: {where}.inertia = {J!r}: give [Jxx, Jyy, Jzz] or a 3 x 3 matrix (kg m²)")
    for i in range(3):
        if not J[i][i] > 0:
            raise InputError(f"{src}: {where}.inertia: diagonal entry {i} = {J[i][i]!r} must be positive")
    diag = [J[i][i] for i in range(3)]
    if any(diag[i] > diag[(i + 1) % 3] + diag[(i + 2) % 3] * (1 + 1e-12) for i in range(3)):
        raise InputError(f"{src}: {where}.inertia = {diag}: violates the triangle inequality "
                         "(J_ii <= J_jj + J_kk); no mass distribution has these moments")
    markers = _markers(src, f"{where}.markers", t.get("markers", {}))
    return RigidBody(name, mass, com, J, markers, _placement(src, where, t))


def _flexible(src, base, name, t, scene_effects, mode_sets, files, body_overrides) -> FlexibleBody:
    where = f"bodies.{name}"
    _known(src, t, FLEX_KEYS, f"[{where}] (kind = \"flexible\")")
    if "body" not in t:
        raise InputError(f"{src}: [{where}] (flexible) needs body = \"BODY.toml\", a body file (docs/body-files.md), "
                         "relative to the scene file")
    arg = _str(src, f"{where}.body", t["body"])
    path = arg if os.path.isabs(arg) else os.path.normpath(os.path.join(base, arg))
    if not os.path.isfile(path):
        raise InputError(f"{src}: {where}.body = '{arg}' does not exist (resolved: {path})")
    modes = t.get("modes", DEFAULT_MODES)
    if modes != DEFAULT_MODES and modes not in mode_sets:
        raise InputError(f"{src}: {where}.modes = {modes!r} is not a mode set of this scene "
                         f"(mode sets: {_names(mode_sets)}; \"{DEFAULT_MODES}\" = the body file's [modes])")
    overrides = t.get("set", {})
    if not isinstance(overrides, dict):
        raise InputError(f"{src}: {where}.set must be a table of body-file keys, "
                         "e.g. set = {\"options.geometric_stiffness\" = true}")
    overrides = {**overrides, **body_overrides}
    bf = files.get(path, overrides)
    body_effects = t.get("effects")
    if body_effects is None:
        eff = _effects.body_effects(scene_effects)
    else:
        if not isinstance(body_effects, list) or any(e not in BODY_EFFECTS for e in body_effects):
            raise InputError(f"{src}: {where}.effects = {body_effects!r}: must be a list from "
                             f"{', '.join(BODY_EFFECTS)} (the body's own; they replace the scene's body effects)")
        eff = tuple(body_effects)
    _effects.check_body(src, where, arg, bf, eff)
    return FlexibleBody(name, path, arg, modes, overrides, eff, _placement(src, where, t),
                        tuple(bf.carries), resolved={DEFAULT_MODES: bf})


def _scene_relative_selection(ms: dict, base: str) -> dict:
    """A mode set whose participation selection names files (select.cases, a select.loads file): those
    names relative to the scene file, made absolute (the body file would read them relative to itself)."""
    sel = ms.get("select")
    if not isinstance(sel, dict):
        return ms
    sel = dict(sel)

    def resolve(p):
        return p if not isinstance(p, str) or os.path.isabs(p) else os.path.normpath(os.path.join(base, p))

    if isinstance(sel.get("cases"), list):
        sel["cases"] = [resolve(c) for c in sel["cases"]]
    from reduction.body_file import MEASURED

    if isinstance(sel.get("loads"), str) and sel["loads"] != MEASURED:
        sel["loads"] = resolve(sel["loads"])
    return {**ms, "select": sel}


def _check_mode_sets(src, bodies, mode_sets, variants, files) -> dict:
    """Every mode set a body can take (its own, and each variant's) must be valid for its body file.

    Returns the bodies with each such mode set's BodyFile in ``resolved``.
    """
    out = dict(bodies)
    for name, b in bodies.items():
        if b.kind != "flexible":
            continue
        taken = {b.modes: "its modes"}
        for v in variants.values():
            if name in v.modes:
                taken.setdefault(v.modes[name], f"variant '{v.name}'")
        resolved = dict(b.resolved)
        for ms, why in taken.items():
            if ms == DEFAULT_MODES:
                continue
            try:
                resolved[ms] = files.get(b.body_file, {**b.overrides, "modes": dict(mode_sets[ms])})
            except InputError as exc:
                raise InputError(f"{src}: mode set '{ms}' ({why}) does not fit body '{name}': {exc}") from None
        out[name] = dataclasses.replace(b, resolved=resolved)
    return out


def _marker(src, where, body, marker, bodies, ground_markers, *, optional_on_ground=False):
    if body == GROUND:
        if marker is None:
            if optional_on_ground:
                return None
            raise InputError(f"{src}: {where}: give the ground marker (ground markers: {_names(ground_markers)})")
        if marker not in ground_markers:
            raise InputError(f"{src}: {where} names ground marker '{marker}', which is not defined "
                             f"(ground markers: {_names(ground_markers)}; add it under [ground.markers])")
        return marker
    if body not in bodies:
        raise InputError(f"{src}: {where} names body '{body}', which is not defined "
                         f"(bodies: {_body_list(bodies)}, or \"{GROUND}\")")
    b = bodies[body]
    if marker is None:
        raise InputError(f"{src}: {where}: give the marker on body '{body}' (interfaces: {_names(b.interfaces)})")
    if marker not in b.interfaces:
        owner = f"body file '{b.body_file_arg}'" if b.kind == "flexible" else f"[bodies.{body}.markers]"
        raise InputError(f"{src}: {where} names marker '{marker}', which is not an interface of body '{body}' "
                         f"(interfaces in {owner}: {_names(b.interfaces)})")
    return marker


def _body_list(bodies) -> str:
    """Body names with numbered runs shortened: yoke, panel1..panel6."""
    import re

    out, names = [], list(bodies)
    i = 0
    while i < len(names):
        m = re.fullmatch(r"(.*?)(\d+)", names[i])
        j = i
        if m:
            while j + 1 < len(names):
                m2 = re.fullmatch(r"(.*?)(\d+)", names[j + 1])
                if not (m2 and m2.group(1) == m.group(1) and int(m2.group(2)) == int(m.group(2)) + (j + 1 - i)):
                    break
                j += 1
        out.append(names[i] if j - i < 2 else f"{names[i]}..{names[j]}")
        if 0 < j - i < 2:
            out.extend(names[i + 1:j + 1])
        i = j + 1
    return ", ".join(out)


def _joints(src, items, bodies, ground_markers) -> tuple[Joint, ...]:
    if not isinstance(items, list):
        raise InputError(f"{src}: joints must be an array of tables [[joints]]")
    out, seen = [], set()
    for i, t in enumerate(items):
        _known(src, t, JOINT_KEYS, f"[[joints]] #{i + 1}")
        name = _str(src, f"joints[{i}].name", t.get("name", f"joint{i + 1}"))
        where = f"joint '{name}'"
        if name in seen:
            raise InputError(f"{src}: two joints are named '{name}'; give each a distinct name")
        seen.add(name)
        jt = t.get("type")
        if jt not in JOINT_TYPES:
            raise InputError(f"{src}: {where}: type = {jt!r}: must be one of {', '.join(JOINT_TYPES)}")
        for k in ("body1", "body2"):
            if k not in t:
                raise InputError(f"{src}: {where} needs {k} (a body name or \"{GROUND}\")")
            _str(src, f"{where} {k}", t[k])
        b1, b2 = t["body1"], t["body2"]
        if b1 == b2:
            raise InputError(f"{src}: {where} joins body '{b1}' to itself; body1 and body2 must differ")
        m1 = _marker(src, f"{where} marker1", b1, t.get("marker1"), bodies, ground_markers, optional_on_ground=True)
        m2 = _marker(src, f"{where} marker2", b2, t.get("marker2"), bodies, ground_markers, optional_on_ground=True)
        if m1 is None and m2 is None:
            raise InputError(f"{src}: {where}: at least one side needs a marker")
        axis = None
        if jt in AXIS_JOINTS:
            if "axis" not in t:
                raise InputError(f"{src}: {where} ({jt}) needs axis = [x, y, z], the joint axis in the inertial "
                                 "frame at t = 0")
            axis = _unit(src, f"{where} axis", t["axis"])
        elif "axis" in t:
            raise InputError(f"{src}: {where}: a {jt} joint has no axis; remove axis")
        comps = t.get("components", list(COMPONENTS))
        if "components" in t and jt != "spherical":
            raise InputError(f"{src}: {where}: components applies to spherical joints (a point constraint on "
                             f"selected translations); remove it from the {jt} joint")
        if (not isinstance(comps, list) or not comps or any(c not in COMPONENTS for c in comps)
                or len(set(comps)) != len(comps)):
            raise InputError(f"{src}: {where} components = {comps!r}: give distinct names from x, y, z "
                             "(the inertial translation components held), e.g. [\"x\", \"z\"]")
        pin = None
        if "pin" in t:
            if jt != "revolute":
                raise InputError(f"{src}: {where}: pin (a second hinge seat) applies to revolute joints; remove it "
                                 f"from the {jt} joint")
            pv = t["pin"]
            if not (isinstance(pv, list) and len(pv) == 2 and all(isinstance(x, str) for x in pv)):
                raise InputError(f"{src}: {where} pin = {pv!r}: give the second seat's markers [marker on "
                                 f"{b1}, marker on {b2}] (\"\" for the ground side)")
            p1 = _marker(src, f"{where} pin marker1", b1, pv[0] or None, bodies, ground_markers,
                         optional_on_ground=True)
            p2 = _marker(src, f"{where} pin marker2", b2, pv[1] or None, bodies, ground_markers,
                         optional_on_ground=True)
            if p2 is None or (p1, p2) == (m1, m2) or p2 == m2:
                raise InputError(f"{src}: {where} pin = {pv!r}: the second seat needs its own marker on {b2} "
                                 f"(not {m2!r}, the first seat's)")
            pin = (p1, p2)
        out.append(Joint(name, jt, b1, m1, b2, m2, axis, tuple(comps), pin))
    return tuple(out)


def _joint_ref(src, where, t, joints, types=None) -> str:
    by = {j.name: j for j in joints}
    if "joint" not in t:
        raise InputError(f"{src}: {where} needs joint = NAME (joints: {_names(by)})")
    j = t["joint"]
    if j not in by:
        raise InputError(f"{src}: {where} names joint '{j}', which is not defined (joints: {_names(by)})")
    if types and by[j].type not in types:
        raise InputError(f"{src}: {where} acts on joint '{j}', a {by[j].type} joint; it needs a "
                         f"{' or '.join(types)} joint")
    return j


def _forces(src, items, bodies, ground_markers, joints, t_end) -> tuple[Force, ...]:
    if not isinstance(items, list):
        raise InputError(f"{src}: forces must be an array of tables [[forces]]")
    out, seen = [], set()
    for i, t in enumerate(items):
        if not isinstance(t, dict):
            raise InputError(f"{src}: [[forces]] #{i + 1} must be a table")
        ft = t.get("type")
        if ft not in FORCE_TYPES:
            raise InputError(f"{src}: [[forces]] #{i + 1}: type = {ft!r}: must be one of {', '.join(FORCE_TYPES)}")
        name = _str(src, f"forces[{i}].name", t.get("name", f"{ft}{i + 1}"))
        where = f"force '{name}' ({ft})"
        _known(src, t, FORCE_KEYS[ft], where)
        if name in seen:
            raise InputError(f"{src}: two force elements are named '{name}'; give each a distinct name")
        seen.add(name)
        p = {}
        if ft == "spring_damper":
            for k in ("body1", "body2"):
                if k not in t:
                    raise InputError(f"{src}: {where} needs {k}")
            p["body1"], p["body2"] = t["body1"], t["body2"]
            p["marker1"] = _marker(src, f"{where} marker1", t["body1"], t.get("marker1"), bodies, ground_markers)
            p["marker2"] = _marker(src, f"{where} marker2", t["body2"], t.get("marker2"), bodies, ground_markers)
            p["stiffness"] = _number(src, f"{where} stiffness", t.get("stiffness", 0.0), nonnegative=True)
            p["damping"] = _number(src, f"{where} damping", t.get("damping", 0.0), nonnegative=True)
            p["length"] = _number(src, f"{where} length", t.get("length", 0.0), nonnegative=True)
        elif ft in ("torsion_spring", "constant_torque", "latch"):
            p["joint"] = _joint_ref(src, where, t, joints, ("revolute",))
            if ft == "torsion_spring":
                if "stiffness" not in t:
                    raise InputError(f"{src}: {where} needs stiffness in N·m/rad")
                p["stiffness"] = _number(src, f"{where} stiffness", t.get("stiffness"), nonnegative=True)
                p["damping"] = _number(src, f"{where} damping", t.get("damping", 0.0), nonnegative=True)
                p["angle0_deg"] = _number(src, f"{where} angle0_deg", t.get("angle0_deg", 0.0))
            elif ft == "constant_torque":
                if "torque" not in t:
                    raise InputError(f"{src}: {where} needs torque in N·m (about the joint axis)")
                p["torque"] = _number(src, f"{where} torque", t["torque"])
            else:
                if "angle_deg" not in t or "stiffness" not in t:
                    raise InputError(f"{src}: {where} needs angle_deg (where it engages) and stiffness (N·m/rad)")
                p["angle_deg"] = _number(src, f"{where} angle_deg", t["angle_deg"])
                p["stiffness"] = _number(src, f"{where} stiffness", t["stiffness"], positive=True)
                p["damping"] = _number(src, f"{where} damping", t.get("damping", 0.0), nonnegative=True)
                p["capture_deg"] = _number(src, f"{where} capture_deg", t.get("capture_deg", 0.0), nonnegative=True)
        elif ft == "motor":
            p["joint"] = _joint_ref(src, where, t, joints, ("revolute",))
            # a start at or after t_end is allowed: the motor holds the joint for the whole (shortened) run
            p["start"] = _number(src, f"{where} start", t.get("start", 0.0), nonnegative=True)
            prof = t.get("profile")
            if prof is None:
                raise InputError(f"{src}: {where} needs profile = {{type = \"smooth_step\", duration = s, "
                                 "angle_deg = deg}}")
            _known(src, prof, PROFILE_KEYS, f"{where} profile")
            if prof.get("type") not in PROFILES:
                raise InputError(f"{src}: {where} profile.type = {prof.get('type')!r}: must be one of "
                                 f"{', '.join(PROFILES)}")
            p["profile"] = {"type": prof["type"],
                            "duration": _number(src, f"{where} profile.duration", prof.get("duration"), positive=True),
                            "angle_deg": _number(src, f"{where} profile.angle_deg", prof.get("angle_deg"))}
        elif ft == "point_force":
            if "body" not in t or "force" not in t:
                raise InputError(f"{src}: {where} needs body, marker and force = [Fx, Fy, Fz] (N, inertial axes)")
            p["body"] = t["body"]
            p["marker"] = _marker(src, f"{where} marker", t["body"], t.get("marker"), bodies, {})
            p["force"] = _vec3(src, f"{where} force", t["force"])
            tf = t.get("time", {"type": "constant"})
            _known(src, tf, ("type", "frequency_hz", "phase_deg", "duration"), f"{where} time")
            if tf.get("type") not in TIME_FUNCTIONS:
                raise InputError(f"{src}: {where} time.type = {tf.get('type')!r}: must be one of "
                                 f"{', '.join(TIME_FUNCTIONS)} (sine: force·sin(2π f t + phase); smooth_step, "
                                 "ramp: force·s(t/duration), held after duration)")
            if tf["type"] in PROFILES:
                if set(tf) != {"type", "duration"}:
                    raise InputError(f"{src}: {where} time: type = \"{tf['type']}\" takes duration = s (the "
                                     "length of the rise) and no other keys")
                p["time"] = {"type": tf["type"],
                             "duration": _number(src, f"{where} time.duration", tf["duration"], positive=True)}
            elif tf["type"] == "sine":
                p["time"] = {"type": "sine",
                             "frequency_hz": _number(src, f"{where} time.frequency_hz", tf.get("frequency_hz"),
                                                     positive=True),
                             "phase_deg": _number(src, f"{where} time.phase_deg", tf.get("phase_deg", 0.0))}
            elif len(tf) > 1:
                raise InputError(f"{src}: {where} time: type = \"constant\" takes no other keys")
            else:
                p["time"] = {"type": "constant"}
        elif ft == "cable_loop":
            strands, hinges = t.get("strands"), t.get("hinges")
            if (strands is None) == (hinges is None):
                raise InputError(f"{src}: {where}: give either hinges = [\"J1\", \"J2\"] with radii = [r1, r2] "
                                 "(a loop clamped to pulleys on two neighbouring hinges) or strands = "
                                 "[[\"body.marker\", \"body.marker\"], ...] (strands over frictionless pulleys)")
            if strands is not None:
                if not isinstance(strands, list) or not strands:
                    raise InputError(f"{src}: {where} needs strands = [[\"body.marker\", \"body.marker\"], ...]")
                p["strands"] = tuple(_strand(src, f"{where} strand {k + 1}", s, bodies, joints)
                                     for k, s in enumerate(strands))
                if "radii" in t:
                    raise InputError(f"{src}: {where}: radii belong to a loop over hinge pulleys (hinges = ...); "
                                     "remove radii")
            else:
                p["hinges"] = _hinge_pair(src, where, hinges, joints)
                radii = t.get("radii")
                if (not isinstance(radii, list) or len(radii) != 2
                        or not all(isinstance(r, (int, float)) and not isinstance(r, bool) and r > 0 for r in radii)):
                    raise InputError(f"{src}: {where} radii = {radii!r}: give the two pulley radii in m, e.g. "
                                     "radii = [0.05, 0.05] (a 2 : 1 pair makes the second hinge turn twice as fast)")
                p["radii"] = (float(radii[0]), float(radii[1]))
            p["pretension"] = _number(src, f"{where} pretension", t.get("pretension", 0.0), nonnegative=True)
            if "stiffness" not in t:
                raise InputError(f"{src}: {where} needs stiffness, the axial stiffness of a strand in N/m")
            p["stiffness"] = _number(src, f"{where} stiffness", t["stiffness"], positive=True)
            p["damping"] = _number(src, f"{where} damping", t.get("damping", 0.0), nonnegative=True)
        out.append(Force(name, ft, p))
    return tuple(out)


def _hinge_pair(src, where, hinges, joints) -> tuple[str, str]:
    by = {j.name: j for j in joints}
    if not (isinstance(hinges, list) and len(hinges) == 2 and all(isinstance(h, str) for h in hinges)):
        raise InputError(f"{src}: {where} hinges = {hinges!r}: give two revolute joint names, e.g. "
                         "hinges = [\"h1\", \"h2\"]")
    for h in hinges:
        if h not in by:
            raise InputError(f"{src}: {where} hinges names joint '{h}', which is not defined (joints: {_names(by)})")
        if by[h].type != "revolute":
            raise InputError(f"{src}: {where}: hinge '{h}' is a {by[h].type} joint; the pulleys sit on revolute joints")
    j1, j2 = by[hinges[0]], by[hinges[1]]
    if hinges[0] == hinges[1] or not ({j1.body1, j1.body2} & {j2.body1, j2.body2}) - {GROUND}:
        raise InputError(f"{src}: {where}: hinges '{hinges[0]}' and '{hinges[1]}' share no body; a loop runs along "
                         "the body between two neighbouring hinges")
    return hinges[0], hinges[1]


def _strand(src, where, s, bodies, joints):
    if not (isinstance(s, list) and len(s) == 2 and all(isinstance(e, str) and "." in e for e in s)):
        raise InputError(f"{src}: {where} = {s!r}: give two attachments \"body.marker\", "
                         "e.g. [\"panel1.pulley_y1\", \"panel2.pulley_y0\"]")
    ends = []
    for e in s:
        body, marker = e.split(".", 1)
        ends.append((body, _marker(src, f"{where} end '{e}'", body, marker, bodies, {})))
    (b1, _), (b2, _) = ends
    joined = any({j.body1, j.body2} == {b1, b2} for j in joints)
    if not joined:
        raise InputError(f"{src}: {where} runs from '{b1}' to '{b2}', which share no joint; a cable loop's strands "
                         "join neighbouring bodies (add the joint or attach the strand to a neighbour)")
    return tuple(ends)


def _variants(src, t, bodies, mode_sets) -> dict:
    _known(src, t, tuple(t) if isinstance(t, dict) else (), "[variants]")
    flex = [n for n, b in bodies.items() if b.kind == "flexible"]
    out = {}
    for name, v in t.items():
        where = f"variant '{name}'"
        _known(src, v, VARIANT_KEYS, f"[variants.{name}]")
        m = v.get("modes", {})
        if not isinstance(m, dict) or not m:
            raise InputError(f"{src}: {where} needs modes = {{BODY-or-pattern = \"MODE_SET\"}}, e.g. "
                             "modes = {yoke = \"em15\", \"panel*\" = \"em8\"}")
        chosen = {}
        for pattern, ms in m.items():
            hits = [n for n in flex if fnmatch.fnmatchcase(n, pattern)]
            if not hits:
                raise InputError(f"{src}: {where} modes names '{pattern}', which matches no flexible body "
                                 f"(flexible bodies: {_body_list({n: 0 for n in flex})})")
            if ms != DEFAULT_MODES and ms not in mode_sets:
                raise InputError(f"{src}: {where} gives '{pattern}' mode set {ms!r}, which is not defined "
                                 f"(mode sets: {_names(mode_sets)})")
            for n in hits:
                chosen[n] = ms
        out[name] = Variant(name, str(v.get("description", "")), chosen)
    return out


def _output(src, t, bodies, t_end) -> dict:
    _known(src, t, OUTPUT_KEYS, "[output]")
    dt = _number(src, "output.dt", t.get("dt", t_end / 1000.0), positive=True)
    if dt > t_end:
        raise InputError(f"{src}: output.dt = {dt} s exceeds t_end = {t_end} s")
    q = t.get("quantities", [])
    if not isinstance(q, list) or any(x not in OUTPUT_QUANTITIES for x in q):
        raise InputError(f"{src}: output.quantities = {q!r}: must be a list from {', '.join(OUTPUT_QUANTITIES)}")
    markers = []
    for k, m in enumerate(t.get("markers", [])):
        where = f"output.markers[{k}]"
        _known(src, m, ("marker", "quantities"), where)
        ref = _str(src, f"{where}.marker", m.get("marker"))
        if "." not in ref:
            raise InputError(f"{src}: {where}.marker = {ref!r}: give \"body.marker\", e.g. \"panel6.centre\"")
        body, marker = ref.split(".", 1)
        _marker(src, where, body, marker, bodies, {})
        mq = m.get("quantities", list(MARKER_QUANTITIES))
        if not isinstance(mq, list) or any(x not in MARKER_QUANTITIES for x in mq):
            raise InputError(f"{src}: {where}.quantities = {mq!r}: must be a list from {', '.join(MARKER_QUANTITIES)} "
                             "(translations in m, rotations in rad)")
        markers.append({"body": body, "marker": marker, "quantities": tuple(mq)})
    return {"dt": dt, "quantities": tuple(q), "markers": tuple(markers)}
