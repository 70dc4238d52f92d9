"""Participation selections from the interface loads a scene study measures in its reference run.

The paper's section 5 proposes, as further research for the solar-array wing, the eigenmodes that
matter for the loads the wing actually carries: participation factors of the free-free eigenmodes
for the interface loads at its static equilibria (after the jump-out, after latching). A scene
study asks for them with

    [reference]
    loads_at = [249.0, 500.0]        # s: the times whose interface loads are measured

    [variants."model 5".set]
    "mode_sets.pf5" = { eigen = 20, frm = "all-interfaces", select = { count = 5, loads = "measured",
                        points = ["root_a", "root_b", "tip_a", "tip_b"] } }

The reference's levels record every flexible body's interface loads (the scene output quantity
``interface_loads``: System.interface_loads, body frame) and keep those at the ``loads_at`` times in
their result (``interface_loads``: [{"t", "bodies": {body: {interface: [Fx..Mz]}}}]). After the
reference has run, :func:`resolve` puts them into each such mode set: one load set per scene body
that takes the mode set in the variant and per time, so a mode set shared by six panels selects
for all six panels' loads at both times (a factor is a mode's largest share over the sets; a set
whose loads are negligible beside the others', :data:`NEGLIGIBLE_SET`, is left out and said). The
loads are inline in the variant's overrides, so its content hash (and the modal data cache key)
changes with them.

When the study file is read, a placeholder load set stands in for "measured" (a unit force at the
selection's first point), so that the scene and its body files are checked with everything else
before any run.
"""
from __future__ import annotations

import copy
import dataclasses

import numpy as np

from core.errors import InputError, NomoError
from reduction.body_file import MEASURED

__all__ = ["NEGLIGIBLE_SET", "measured_mode_sets", "placeholder", "recorded_loads", "resolve", "significant"]

#: A measured load set whose largest force and largest moment are both at most this fraction of the largest
#: over the sets of its mode set is left out. A participation factor is a mode's largest share in any one
#: state, whatever the state's size, so such a set would weigh as much as the states that deform the bodies:
#: e.g. the wing's last panel at rest, whose hinge spring and cable pulley act on one seat and cancel (what is
#: left is the rest of its ringing: 2.5e-3 N against 600 N on the other panels in the solar_array study).
NEGLIGIBLE_SET = 1e-3


def measured_mode_sets(over: dict) -> list[str]:
    """The mode sets that scene overrides ``over`` define whole ("mode_sets.NAME" = {...}) with
    select.loads = "measured"."""
    out = []
    for key, value in over.items():
        parts = key.split(".")
        if (len(parts) == 2 and parts[0] == "mode_sets" and isinstance(value, dict)
                and isinstance(value.get("select"), dict) and value["select"].get("loads") == MEASURED):
            out.append(parts[1])
    return out


def _with_loads(over: dict, loads: dict) -> dict:
    """``over`` with each named mode set's select.loads replaced ({mode set: [load-set tables]})."""
    out = dict(over)
    for ms, sets in loads.items():
        value = copy.deepcopy(out[f"mode_sets.{ms}"])
        value["select"]["loads"] = sets
        out[f"mode_sets.{ms}"] = value
    return out


def placeholder(src: str, where: str, over: dict) -> dict:
    """``over`` with a unit-force load set for every measured selection (to check the scene before any run)."""
    loads = {}
    for ms in measured_mode_sets(over):
        points = over[f"mode_sets.{ms}"]["select"].get("points")
        if not isinstance(points, list) or not points or not isinstance(points[0], str):
            raise InputError(f"{src}: {where} mode set '{ms}': select.points = {points!r}: give the interfaces "
                             "whose motion counts, e.g. points = [\"tip\"]")
        loads[ms] = [{"name": "placeholder", "interfaces": {points[0]: [1.0, 0.0, 0.0]}}]
    return _with_loads(over, loads)


def users(scene, variant: str | None, ms: str) -> list[str]:
    """The flexible bodies of ``scene`` that take mode set ``ms`` in ``variant``."""
    sc = scene.with_variant(variant)
    return [n for n, b in sc.bodies.items() if b.kind == "flexible" and b.modes == ms]


def recorded_loads(times, outputs: dict, bodies: dict, loads_at) -> list[dict]:
    """The interface loads at the output times nearest ``loads_at`` of a run that recorded them.

    times: the output times (s); outputs: {name: history} with load.BODY.INTERFACE.Fx..Mz;
    bodies: {flexible body: its interfaces}. Returns [{"t", "asked_t", "bodies": {body: {interface: [6]}}}].
    """
    from scenes.simulate import LOAD_OUTPUTS

    t = np.asarray(times, dtype=float)
    out = []
    for asked in loads_at:
        k = int(np.argmin(np.abs(t - asked)))
        rec = {name: {i: [float(outputs[f"load.{name}.{i}.{c}"][k]) for c, _ in LOAD_OUTPUTS] for i in ifaces}
               for name, ifaces in bodies.items()}
        out.append({"t": float(t[k]), "asked_t": float(asked), "bodies": rec})
    return out


def significant(sets: list[dict]) -> tuple[list[dict], list[str]]:
    """(kept, names left out) of load-set tables: out if both their largest |F| and largest |M| are below
    NEGLIGIBLE_SET of the largest over ``sets`` (each in its own unit)."""
    def peak(t, part):
        return max((abs(x) for v in t["interfaces"].values() for x in v[part]), default=0.0)

    top_f = max(peak(t, slice(0, 3)) for t in sets) if sets else 0.0
    top_m = max(peak(t, slice(3, 6)) for t in sets) if sets else 0.0
    kept, out = [], []
    for t in sets:
        small = peak(t, slice(0, 3)) <= NEGLIGIBLE_SET * top_f and peak(t, slice(3, 6)) <= NEGLIGIBLE_SET * top_m
        (out if small else kept).append(t["name"] if small else t)
    return kept, out


def resolve(study, reference: dict, say=None):
    """``study`` with each variant's measured selections given the loads of ``reference`` (its result)."""
    from scenes.simulate import load_scene_with

    if not any(measured_mode_sets(v.scene_overrides) for v in study.variants):
        return study
    measured = reference.get("cases", {}).get("scene", {}).get("interface_loads")
    if not measured:
        raise NomoError(f"{study.source}: the reference's result holds no interface loads, but variants select "
                        "modes from them; rerun the reference (its inputs include [reference] loads_at)")
    variants = []
    for v in study.variants:
        names = measured_mode_sets(v.scene_overrides)
        if not names:
            variants.append(v)
            continue
        scene = load_scene_with(study.scene, placeholder(study.source, v.name, v.scene_overrides))
        loads = {}
        for ms in names:
            sets = []
            for state in measured:
                for body in users(scene, v.scene_variant, ms):
                    table = {i: f for i, f in state["bodies"][body].items() if any(x != 0.0 for x in f)}
                    if table:
                        sets.append({"name": f"{body} at t = {state['t']:g} s", "interfaces": table})
            sets, skipped = significant(sets)
            if say is not None and skipped:
                say(f"  {v.name}: mode set '{ms}': {len(skipped)} measured load set(s) left out, their loads "
                    f"below {NEGLIGIBLE_SET:g} of the largest ({', '.join(skipped)})")
            if not sets:
                raise NomoError(f"{study.source}: variant '{v.name}': mode set '{ms}' selects from the measured "
                                "loads, but its bodies carry none at the loads_at times")
            loads[ms] = sets
        variants.append(dataclasses.replace(v, scene_overrides=_with_loads(v.scene_overrides, loads)))
    return dataclasses.replace(study, variants=tuple(variants))
