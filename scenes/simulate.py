"""Simulate a scene: compute the artifacts its plan lacks, build the multibody system, run, write results.

    scene (TOML) ─► plan (scenes/plan.py: modal data per body, keyed by content hash)
                 ─► missing modal data computed (reduction.reduce_body) into the cache
                 ─► System (multibody): bodies, joints, force elements, events, effects as listed
                 ─► GeneralizedAlpha, fixed step [solver].dt, outputs every [output].dt
                 ─► DIR/results.h5, DIR/outputs.csv, DIR/plots/*.png, DIR/summary.json

Only what the scene's effects call for is read or assembled (the terms each effect switches on are
scenes/effects.py's table): a body without ``flexibility`` is rigid with the file's mass properties;
unit geometric stiffness matrices are used only with ``geometric_stiffening``; structural damping
only with ``structural_damping``; gravity only with ``gravity``. The multibody run is serial (rank 0);
the reductions run on all ranks. scenes/run.py runs the whole pipeline (``run_scene``).
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from core.errors import InputError
from core.parallel import run_on_root
from scenes import effects
from scenes.scene import GROUND, Scene

#: bare --set keys and the table they belong to
SET_ALIASES = {"t_end": "scene.t_end", "title": "scene.title", "effects": "scene.effects",
               "gravity": "scene.gravity", "dt": "solver.dt", "rho_inf": "solver.rho_inf", "tol": "solver.tol",
               "local_error_tol": "solver.local_error_tol"}


def load_scene_with(path: str, overrides: dict | None = None, body_overrides: dict | None = None) -> Scene:
    """The scene at ``path`` with ``--set`` overrides ({dotted key: value}) applied before it is checked.

    ``body_overrides`` ({body-file key: value}, e.g. {"mesh.size": 0.3}) are added to every flexible
    body's body-file overrides (so they reach the plan's content hashes and `nomo reduce --set`); the
    body files are read once, with them (scenes.scene.parse_scene).
    """
    from core.input_checks import read_toml, set_dotted
    from scenes.scene import parse_scene

    raw, text = read_toml(path, "scene file")
    for key, value in (overrides or {}).items():
        dotted = SET_ALIASES.get(key, key)
        if "." not in dotted:
            raise InputError(f"--set {key}={value!r}: give a dotted key into the scene file (e.g. scene.t_end, "
                             f"solver.dt, output.dt, forces.motor.start) or one of {', '.join(SET_ALIASES)}")
        head, _, rest = dotted.partition(".")
        if head in ("forces", "joints"):
            # arrays of tables are addressed by element name: forces.motor.start = 20
            items = raw.get(head, []) if isinstance(raw.get(head, []), list) else []
            name, _, sub = rest.partition(".")
            hits = [t for t in items if isinstance(t, dict) and t.get("name") == name]
            if not hits or not sub:
                names = ", ".join(str(t.get("name")) for t in items if isinstance(t, dict)) or "none"
                raise InputError(f"--set {key}: give {head}.NAME.KEY with NAME one of the [[{head}]] names "
                                 f"({names})")
            set_dotted(hits[0], sub, value)
            continue
        set_dotted(raw, dotted, value)
    scene = parse_scene(raw, source=path, text=text, body_overrides=body_overrides)
    if body_overrides and not any(b.kind == "flexible" for b in scene.bodies.values()):
        raise InputError(f"--body-set: scene '{path}' has no flexible body to apply it to")
    return scene


# ================================================================================= artifacts
def ensure_modal_data(plan, comm, progress=None) -> dict:
    """{body name: modal data path}: every missing modal data file of ``plan`` computed into its cache.

    Collective on ``comm``. Each body's BodyFile is the plan's (read once, by the scene). Files are
    written under a temporary name and renamed, so an interrupted run leaves no partial file; each
    carries its content hash, checked here again: a truncated, corrupt or foreign entry is
    recomputed with a warning (a UserWarning and a progress line). Bodies with equal artifacts (six
    panels from one body file) share one computation, and a lock file per entry
    (``<cache>/<hash>.lock``) makes a concurrent run on the same cache wait and use this run's file
    instead of computing it again.
    """
    import warnings

    from core.files import check_output_folder, file_lock
    from reduction.modal_data import write_modal_data
    from reduction.reduce_body import reduce_body
    from scenes.plan import cache_entry_state

    say = progress or (lambda msg: None)
    paths, done = {}, set()
    todo = [b for b in plan.bodies if b.kind == "flexible"]
    if any(not b.modal_data.cached for b in todo):       # before any reduction: the places it writes to
        from reference.dolfinx_compat import check_jit_cache

        run_on_root(comm, lambda: check_output_folder(plan.cache, f"cache folder '{plan.cache}'", create=True),
                    what="checking the cache folder", error_type=InputError)
        check_jit_cache()
    for b in todo:
        art = b.modal_data
        paths[b.body] = art.path
        if art.hash in done:
            continue
        done.add(art.hash)
        lock = None
        if comm.rank == 0:
            lock = file_lock(os.path.join(plan.cache, f"{art.hash}.lock"))
            lock.__enter__()                     # held while every rank reduces; released below
        try:
            state, why = run_on_root(comm, lambda a=art: cache_entry_state(a.path, a.hash), what="reading the cache")
            if state == "hit":
                continue
            if state == "bad":
                msg = f"cache entry {art.path} for '{b.body}' {why}: recomputing it"
                warnings.warn(msg, stacklevel=2)
                say(f"warning: {msg}")
            say(f"modal data for '{b.body}' ({os.path.basename(b.body_file)}, {b.modes_label}) is not cached: reducing")
            red = reduce_body(b.resolved, comm, progress=progress, command_line=art.command or "")

            def write(path=art.path, data=red.data, key=art.hash):
                write_modal_data(path, data, cache_key=key)   # atomic: a temporary file beside it, renamed

            run_on_root(comm, write, what=f"writing {art.path}")
            say(f"  -> {art.path}")
        finally:
            if lock is not None:
                lock.__exit__(None, None, None)
    return paths


# ================================================================================= the system
@dataclass
class Setup:
    """The multibody system built from a scene and what reads it back."""

    scene: Scene
    system: object
    bodies: dict                     # name -> multibody Body
    joints: dict                     # name -> multibody Joint (revolute, spherical, ..., motors)
    forces: dict                     # name -> force element
    latches: dict                    # name -> Latch
    motors: dict                     # name -> JointMotor
    outputs: dict = field(default_factory=dict)      # name -> function(state) -> float
    units: dict = field(default_factory=dict)        # output name -> unit
    groups: dict = field(default_factory=dict)       # plot/CSV group -> [output names]
    modal_paths: dict = field(default_factory=dict)  # flexible body name -> its modal data file
    stress: dict = field(default_factory=dict)       # body name -> multibody.stress.StressRecovery ("stresses")


def _placement_point(scene_body, body, marker: str) -> np.ndarray:
    R = np.asarray(scene_body.placement.rotation, dtype=float)
    return np.asarray(scene_body.placement.position, dtype=float) + R @ body.markers[marker].point


def build_system(scene: Scene, modal_paths: dict) -> Setup:
    """The multibody System of ``scene`` (its variant applied already) with the modal data in ``modal_paths``."""
    from multibody import (
        MarkerLoad,
        RevoluteJoint,
        RotationalSpringDamper,
        SphericalJoint,
        SpringDamper,
        System,
        flexible_body,
        rigid_body,
    )
    from multibody.joints import FixedJoint, InlineJoint, PinnedRevoluteJoint, PrismaticJoint

    sys = System(**effects.system_terms(scene.effects, scene.gravity))
    bodies = {}
    for name, b in scene.bodies.items():
        if b.kind == "rigid":
            body = rigid_body(name, b.mass, b.com, np.asarray(b.inertia), markers=dict(b.markers))
        else:
            body = flexible_body(modal_paths[name], name, **effects.body_terms(b.effects))
        sys.add_body(body)
        sys.set_initial(body, position=b.placement.position, orientation=np.asarray(b.placement.rotation))
        bodies[name] = body

    def marker(body_name, marker_name, joint_name, other=None):
        if body_name == GROUND:
            if marker_name is not None:
                return sys.ground.markers.get(marker_name) or sys.ground.marker(
                    marker_name, scene.ground_markers[marker_name])
            ob, om = other
            return sys.ground.marker(f"{joint_name}@ground", _placement_point(scene.bodies[ob], bodies[ob], om))
        return bodies[body_name].marker(marker_name)

    joints = {}
    kinds = {"revolute": RevoluteJoint, "spherical": SphericalJoint, "fixed": FixedJoint, "prismatic": PrismaticJoint}
    for j in scene.joints:
        m1 = marker(j.body1, j.marker1, j.name, (j.body2, j.marker2))
        m2 = marker(j.body2, j.marker2, j.name, (j.body1, j.marker1))
        if j.type == "spherical":
            joint = SphericalJoint(j.name, m1, m2, components=j.components)
        elif j.type == "revolute" and j.pin is not None:
            # a two-seat hinge: the point at this seat, the axis held by the second (statically determinate)
            joint = PinnedRevoluteJoint(j.name, m1, m2, axis=j.axis)
            pm1 = marker(j.body1, j.pin[0], f"{j.name}.pin", (j.body2, j.pin[1]))
            pm2 = marker(j.body2, j.pin[1], f"{j.name}.pin", (j.body1, j.pin[0]))
            joints[f"{j.name}.pin"] = sys.add_joint(InlineJoint(f"{j.name}.pin", pm1, pm2, axis=j.axis))
        elif j.type in ("revolute", "prismatic"):
            joint = kinds[j.type](j.name, m1, m2, axis=j.axis)
        else:
            joint = kinds[j.type](j.name, m1, m2)
        joints[j.name] = sys.add_joint(joint)

    forces, latches, motors = {}, {}, {}
    for f in scene.forces:
        p = f.params
        if f.type == "spring_damper":
            el = SpringDamper(f.name, marker(p["body1"], p["marker1"], f.name), marker(p["body2"], p["marker2"], f.name),
                              p["stiffness"], p["damping"], free_length=p["length"] or None)
        elif f.type == "torsion_spring":
            el = RotationalSpringDamper(f.name, joints[p["joint"]], p["stiffness"], p["damping"],
                                        rest_angle=math.radians(p["angle0_deg"]))
        elif f.type == "constant_torque":
            el = RotationalSpringDamper(f.name, joints[p["joint"]], 0.0, 0.0, torque=p["torque"])
        elif f.type == "cable_loop" and "hinges" in p:
            from multibody.pulley_loops import PulleyLoop

            el = PulleyLoop(f.name, joints[p["hinges"][0]], joints[p["hinges"][1]], *p["radii"], p["stiffness"],
                            pretension=p["pretension"], damping=p["damping"])
        elif f.type == "cable_loop":
            from multibody.cables import CableLoop

            strands = [(bodies[a].marker(ma), bodies[b].marker(mb)) for (a, ma), (b, mb) in p["strands"]]
            el = CableLoop(f.name, strands, p["stiffness"], pretension=p["pretension"], damping=p["damping"])
        elif f.type == "motor":
            from multibody.motors import JointMotor

            prof = p["profile"]
            motor = JointMotor(f.name, joints[p["joint"]], p["start"], prof["type"], prof["duration"],
                               math.radians(prof["angle_deg"]))
            sys.add_joint(motor)
            motors[f.name] = motor
            continue
        elif f.type == "latch":
            from multibody.latches import Latch

            latch = Latch(f.name, joints[p["joint"]], math.radians(p["angle_deg"]), p["stiffness"], p["damping"],
                          capture=math.radians(p["capture_deg"]))
            latch.attach(sys)
            latches[f.name] = latch
            continue
        elif f.type == "point_force":
            F = np.asarray(p["force"], dtype=float)
            tf = p["time"]
            if tf["type"] == "sine":
                om, ph = 2.0 * math.pi * tf["frequency_hz"], math.radians(tf["phase_deg"])
                fn = (lambda t, F=F, om=om, ph=ph: F * math.sin(om * t + ph))
            elif tf["type"] in ("smooth_step", "ramp"):
                from multibody.motors import profile_shape

                fn = (lambda t, F=F, kind=tf["type"], T=tf["duration"]:
                      F * profile_shape(kind, min(max(t / T, 0.0), 1.0))[0])
            else:
                fn = (lambda t, F=F: F)
            el = MarkerLoad(f.name, bodies[p["body"]].marker(p["marker"]), force=fn)
        else:  # pragma: no cover - the scene checks types
            raise InputError(f"{scene.source}: force '{f.name}': type {f.type} is not built")
        sys.add_force(el)
        forces[f.name] = el

    # a latch on a motor-driven joint takes over: the motor gear unit is switched off when it engages
    for latch in latches.values():
        for motor in motors.values():
            if motor.joint is latch.joint:
                _release_on_latch(latch, motor)

    setup = Setup(scene, sys, bodies, joints, forces, latches, motors, modal_paths=dict(modal_paths))
    _define_outputs(setup)
    return setup


def _release_on_latch(latch, motor) -> None:
    ev = latch.event
    inner = ev.action

    def action(t, state, system, inner=inner):
        out = inner(t, state, system) if inner is not None else None
        motor.active = False
        return out

    ev.action = action


# ================================================================================= outputs
def _define_outputs(setup: Setup) -> None:
    from multibody.cables import CableLoop
    from multibody.joints import RevoluteJoint
    from multibody.pulley_loops import PulleyLoop
    from multibody.rotations import rotation_vector_of

    sc, sys = setup.scene, setup.system
    q = sc.output["quantities"]
    out, units, groups = setup.outputs, setup.units, setup.groups

    def add(group, name, fn, unit):
        out[name] = fn
        units[name] = unit
        groups.setdefault(group, []).append(name)

    if "hinge_angles" in q:
        for j in setup.joints.values():
            if isinstance(j, RevoluteJoint):
                add("hinge_angles", f"angle.{j.name}", (lambda st, j=j: math.degrees(st.joint_angle(j))), "deg")
    if "cable_forces" in q:
        for name, el in setup.forces.items():
            if isinstance(el, PulleyLoop):
                add("cable_forces", f"cable.{name}.upper", (lambda st, el=el: el.tensions(st.t, st)[0]), "N")
                add("cable_forces", f"cable.{name}.lower", (lambda st, el=el: el.tensions(st.t, st)[1]), "N")
            elif isinstance(el, CableLoop):
                add("cable_forces", f"cable.{name}", (lambda st, el=el: el.tension(st.t, st)), "N")
    if "joint_forces" in q:
        for j in setup.joints.values():
            add("joint_forces", f"joint_force.{j.name}",
                (lambda st, j=j: _reaction_norm(sys, st, j.name)), "N")
    if "modal_coordinates" in q:
        for name, b in setup.bodies.items():
            for k in range(b.n_modes):
                add(f"modal_coordinates.{name}", f"q.{name}.{k + 1}",
                    (lambda st, b=b, k=k: float(st.body(b).q[k])), "kg^0.5 m")
    if "stresses" in q:
        _stress_outputs(setup, add)
    if "interface_loads" in q:
        _interface_load_outputs(setup, add)
    for m in sc.output["markers"]:
        body = setup.bodies[m["body"]]
        mk = body.marker(m["marker"])
        sys.add_output_marker(mk)
        mdef = body.markers[m["marker"]]
        label = f"{m['body']}.{m['marker']}"
        ref = {}

        def inertial(st, mk=mk, ref=ref):
            ms = st.marker(mk)
            if "p" not in ref:
                ref["p"], ref["Q"] = ms.position.copy(), ms.orientation.copy()
            return ms, ref

        for qty in m["quantities"]:
            axis = "xyz".index(qty[-1])
            if qty in ("x", "y", "z"):
                fn = (lambda st, a=axis, f=inertial: float(f(st)[0].position[a] - f(st)[1]["p"][a]))
                unit = "m"
            elif qty in ("rx", "ry", "rz"):
                fn = (lambda st, a=axis, f=inertial:
                      float(rotation_vector_of(f(st)[0].orientation @ f(st)[1]["Q"].T)[a]))
                unit = "rad"
            elif qty in ("ex", "ey", "ez"):
                fn = (lambda st, a=axis, b=body, U=mdef.motion: float(U[a] @ st.body(b).q) if b.n_modes else 0.0)
                unit = "m"
            else:
                fn = (lambda st, a=axis, b=body, U=mdef.motion: float(U[3 + a] @ st.body(b).q) if b.n_modes else 0.0)
                unit = "rad"
            add(f"marker.{label}", f"{label}.{qty}", fn, unit)


def _stress_outputs(setup: Setup, add) -> None:
    """von Mises histories of every flexible body (multibody/stress.py): at each marker (the nearest cell)
    and the largest over the body ("max"); the peak's place and time go into the summary."""
    from multibody.stress import StressRecovery
    from reduction.modal_data import read_modal_data

    for name, b in setup.bodies.items():
        if not b.n_modes or name not in setup.modal_paths:
            continue
        rec = StressRecovery.from_modal_data(read_modal_data(setup.modal_paths[name]), name, b.n_modes)
        setup.stress[name] = rec

        def vm(st, b=b, rec=rec, key=("von_mises", name)):
            if key not in st.memo:                  # once per state for all of the body's outputs
                st.memo[key] = rec.von_mises(st.body(b).q)
            return st.memo[key]

        add(f"stresses.{name}", f"von_mises.{name}.max", (lambda st, vm=vm: float(vm(st).max())), "Pa")
        for marker, d in b.markers.items():
            c = rec.nearest_cell(d.point)
            add(f"stresses.{name}", f"von_mises.{name}.{marker}", (lambda st, vm=vm, c=c: float(vm(st)[c])), "Pa")


#: the six components of an interface load output, load.BODY.INTERFACE.<component>
LOAD_OUTPUTS = (("Fx", "N"), ("Fy", "N"), ("Fz", "N"), ("Mx", "N·m"), ("My", "N·m"), ("Mz", "N·m"))


def _interface_load_outputs(setup: Setup, add) -> None:
    """load.BODY.INTERFACE.Fx..Mz: the loads on each flexible body at each of its interfaces, in its frame
    (System.interface_loads: joint reactions and force elements' marker loads; zero where nothing acts)."""
    sys = setup.system
    memo: dict = {}

    def loads(st):
        key = (id(st), float(st.t))               # one State per accepted step: all outputs share one evaluation
        if memo.get("key") != key:
            sys.joint_reactions(st)              # fills the reaction coefficients of this state
            memo.update(key=key, value=sys.interface_loads(st))
        return memo["value"]

    for name, b in setup.scene.bodies.items():
        if b.kind != "flexible":
            continue
        for iface in b.interfaces:
            for k, (comp, unit) in enumerate(LOAD_OUTPUTS):
                add(f"interface_loads.{name}", f"load.{name}.{iface}.{comp}",
                    (lambda st, n=name, i=iface, k=k: float(loads(st).get(n, {}).get(i, np.zeros(6))[k])), unit)


def _reaction_norm(sys, state, name) -> float:
    r = sys.joint_reactions(state).get(name)
    return 0.0 if r is None else float(np.linalg.norm(r[2]))


# ================================================================================= run
@dataclass
class Outcome:
    """A finished run: the system it ran, the integrator's result, the JSON summary and the wall time (s)."""

    setup: Setup
    result: object
    summary: dict
    wall_s: float


def run_setup(setup: Setup, progress=None, every_s: float = 10.0) -> Outcome:
    """Integrate ``setup`` to the scene's t_end with progress lines every ``every_s`` s of wall time."""
    from multibody import GeneralizedAlpha

    sc = setup.scene
    sv = sc.solver
    integ = GeneralizedAlpha(setup.system, sv["dt"], rho_inf=sv["rho_inf"], tol=sv["tol"], outputs=setup.outputs,
                             output_every=sv["output_every"], local_error_tol=sv.get("local_error_tol"),
                             dt_min=sv.get("dt_min"), dt_max=sv.get("dt_max"))
    from core.console import Meter, MeterLine

    wall = time.perf_counter()
    meter = Meter(sc.t_end, "s simulated", every_s=every_s)
    meter.due(0.0)                                  # the first line after every_s of wall time

    def report(t, n, n_steps):
        if progress is not None and meter.due(t if n < n_steps else sc.t_end):
            c = integ.counters
            progress(MeterLine(f"{meter.line(min(t, sc.t_end), 'integrator')}; {c.steps} steps, "
                               f"{c.newton_iterations} Newton iterations, {c.rejected_steps} rejected, "
                               f"{len(integ.events)} events"))

    res = integ.run(sc.t_end, progress=report)
    wall_s = time.perf_counter() - wall
    return Outcome(setup, res, summarise(setup, res, wall_s), wall_s)


def summarise(setup: Setup, res, wall_s: float) -> dict:
    """The JSON summary: final joint angles, latch times, peaks, hinge spread, counters, drift, wall time."""
    from multibody.joints import RevoluteJoint

    final = {}
    for j in setup.joints.values():
        if isinstance(j, RevoluteJoint):
            name = f"angle.{j.name}"
            if name in res.outputs:
                final[j.name] = float(res.outputs[name][-1])
    latch_times = {}
    for name, latch in setup.latches.items():
        latch_times[latch.joint.name] = latch.time
    peaks = {}
    for name, v in res.outputs.items():
        v = np.asarray(v, dtype=float)
        if v.size:
            k = int(np.argmax(np.abs(v)))
            peaks[name] = {"value": float(v.flat[k]), "t": float(res.t[k]), "unit": setup.units.get(name, "")}
    spread = _hinge_spread(setup, res)
    stress = {name: rec.peak(res.t, res.body(name)["q"]) for name, rec in setup.stress.items()}
    c = res.counters.as_dict()
    return {"scene": setup.scene.source, "title": setup.scene.title, "t_end": float(res.t[-1]),
            "final_joint_angles_deg": final, "latch_times_s": latch_times, "peaks": peaks,
            "hinge_spread": spread, "stress_peaks": stress, "counters": c,
            "drift": {"max_constraint": res.max_constraint, "max_velocity_constraint": res.max_velocity_constraint,
                      "newton_constraint": res.newton_constraint, "initial_gap": res.initial_gap},
            "events": [{"t": float(t), "event": e} for t, e in res.events],
            "warnings": [str(w) for w in res.warnings],
            "solver": {k: v for k, v in setup.scene.solver.items()}, "ms_per_step": res.ms_per_step,
            "phases": res.phases,
            "wall_s": wall_s}


def _latch_groups(setup: Setup, res) -> dict:
    """{latch angle (deg): [hinge angle outputs]} of the hinges that latch at the same angle (two or more)."""
    groups = {}
    for latch in setup.latches.values():
        name = f"angle.{latch.joint.name}"
        if name in res.outputs:
            groups.setdefault(round(math.degrees(latch.angle), 6), []).append(name)
    return {a: names for a, names in groups.items() if len(names) >= 2}


def hinge_spread_history(setup: Setup, res) -> np.ndarray | None:
    """The hinge spread at each output time (deg): the largest, over the groups of hinges that latch at the
    same angle, of max − min of their angles; None without such a group (or without hinge_angles outputs)."""
    spreads = [np.ptp(np.column_stack([res.outputs[n] for n in names]), axis=1)
               for names in _latch_groups(setup, res).values()]
    return np.max(spreads, axis=0) if spreads else None


def _hinge_spread(setup: Setup, res) -> dict | None:
    """How far apart the latched hinges are: the largest spread (max − min over the hinges that latch at the
    same angle) of their angles over the run, in degrees, and when it occurred."""
    best = None
    for angle, names in _latch_groups(setup, res).items():
        A = np.column_stack([res.outputs[n] for n in names])
        s = A.max(axis=1) - A.min(axis=1)
        k = int(np.argmax(s))
        if best is None or s[k] > best["max_deg"]:
            best = {"max_deg": float(s[k]), "t": float(res.t[k]), "final_deg": float(s[-1]),
                    "hinges": [n.split(".", 1)[1] for n in names], "latch_angle_deg": angle}
    return best


# ================================================================================= files
def write_results(outdir: str, outcome: Outcome, variant: str | None = None, plots: bool = True) -> list[str]:
    """results.h5, outputs.csv, summary.json and plots/*.png in ``outdir``, staged and renamed into place.

    The plots are drawn first: one that fails is left out with a warning in the summary (never the
    other files). results.h5 is built in memory and written with plain file I/O, so a full disk is an
    OutputError naming the file and the fix, and nothing of this run is published. Returns the paths
    written.
    """
    import json

    from core.files import staged_files, write_error
    from reference.hdf5_files import hdf5_image, hdf5_in_memory

    setup, res = outcome.setup, outcome.result
    names = list(setup.outputs)
    files = ["results.h5", "outputs.csv", "summary.json"]
    png = [f"plots/{g.replace('.', '_')}.png" for g in setup.groups] if plots else []
    dests = [os.path.join(outdir, f) for f in files + png]
    from mpi4py import MPI

    failed: dict[int, str] = {}
    with staged_files(dests, comm=MPI.COMM_SELF) as tmp:
        if plots:
            failed = _plots(setup, res, tmp[3:], variant)
            for k, err in failed.items():
                outcome.summary.setdefault("warnings", []).append(
                    f"plot {png[k]} not written ({err}); the other results are complete")
        with hdf5_in_memory() as h:
            h.attrs["schema"] = "nomo-simulation/1"
            h.attrs["scene"] = setup.scene.source
            h.attrs["variant"] = variant or ""
            h.attrs["summary"] = json.dumps(outcome.summary, default=float)
            h["t"] = res.t
            h["t"].attrs["unit"] = "s"
            g = h.create_group("outputs")
            for n in names:
                d = g.create_dataset(n, data=np.asarray(res.outputs[n], dtype=float))
                d.attrs["unit"] = setup.units.get(n, "")
            st = h.create_group("states")
            st["x"] = res.x
            st["w"] = res.w
            for b, (xs, ws) in res.layout.items():
                st.attrs[f"{b}.x"] = [xs.start, xs.stop]
                st.attrs[f"{b}.w"] = [ws.start, ws.stop]
            image = hdf5_image(h)
        target = dests[0]
        try:
            with open(tmp[0], "wb") as fh:
                fh.write(image)
            target = dests[1]
            with open(tmp[1], "w") as fh:
                fh.write(",".join(["t [s]"] + [f"{n} [{setup.units.get(n, '')}]" for n in names]) + "\n")
                cols = [res.t] + [np.asarray(res.outputs[n], dtype=float) for n in names]
                for row in np.column_stack(cols):
                    fh.write(",".join(f"{v:.10g}" for v in row) + "\n")
            target = dests[2]
            with open(tmp[2], "w") as fh:
                json.dump(outcome.summary, fh, indent=2, default=float)
        except OSError as exc:
            raise write_error(target, exc) from None
    return [d for k, d in enumerate(dests) if k < 3 or (k - 3) not in failed]


def _plots(setup: Setup, res, paths, variant) -> dict[int, str]:
    """Draw one PNG per output group; {index: error} of those that failed (their partial files removed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    failed = {}
    latch_t = [lt.time for lt in setup.latches.values() if lt.time is not None]
    for k, ((group, names), path) in enumerate(zip(setup.groups.items(), paths)):
        fig = None
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            fig, ax = plt.subplots(figsize=(8, 4.5))
            for n in names:
                ax.plot(res.t, res.outputs[n], label=n.split(".", 1)[1] if "." in n else n, lw=1)
            for t in latch_t:
                ax.axvline(t, color="0.8", lw=0.6, zorder=0)
            units = sorted({setup.units.get(n, "") for n in names})
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"{group.replace('_', ' ')} [{', '.join(units)}]")
            ax.set_title(f"{setup.scene.title}" + (f" ({variant})" if variant else ""))
            if len(names) <= 12:
                ax.legend(fontsize=7, ncol=2)
            ax.grid(alpha=0.3)
            fig.tight_layout()
            fig.savefig(path, dpi=110)
        except Exception as exc:  # noqa: BLE001 - one plot lost is reported, the other outputs are kept
            failed[k] = f"{type(exc).__name__}: {exc}"
            if os.path.exists(path):
                os.unlink(path)
        finally:
            if fig is not None:
                plt.close(fig)
    return failed
