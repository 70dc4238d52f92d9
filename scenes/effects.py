"""The effects a scene can list, in one table: each one's level, the data it needs, the terms it switches on.

Nothing else spells out what an effect means. The scene checks (scenes/scene.py) read here which
body-file data an effect needs and the message when it is missing; the plan (scenes/plan.py) reads
which body-file flag it sets, so that only what a listed effect asks for is computed, and what it
requests; simulate (scenes/simulate.py) reads which terms of the multibody system it switches on.
The effects, their needs and requests for the user are docs/scenes.md ("Effects and what each
requests").
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

from core.errors import InputError

SCENE = "scene"     # an effect on the whole system
BODY = "body"       # an effect per flexible body (the scene's list, or the body's own)


@dataclass(frozen=True)
class Effect:
    """One effect: its level, what it needs and how a missing need is reported, what it requests and switches on.

    name:      as listed in ``[scene] effects`` or a flexible body's ``effects``
    level:     SCENE (needs the scene's data: gravity) or BODY (needs the body file's data)
    needs:     the check that the data is there: a function of the BodyFile (BODY) or of the scene's
               gravity vector (SCENE); None: nothing is needed
    missing:   the InputError text when ``needs`` fails: it names the input, the value and the fix;
               ``{src}`` (the scene file), ``{where}`` (the body's table), ``{arg}`` (the body file as
               the scene names it) are filled in
    flag:      the body-file key the plan sets to whether the effect is listed (None: none), so that a
               scene without the effect never pays for the data; ``field`` is the BodyFile attribute it sets
    request:   the plan's name of what the effect requests per body ("geometric stiffness")
    detail:    a function of the BodyFile adding to the plan's "requested" line (None: nothing)
    unlisted:  the plan's reason when the effect is not listed (default: "NAME not listed")
    term:      the keyword it switches on: of multibody.flexible_body (BODY) or multibody.System (SCENE)
    requires:  an effect it needs on the same body (it is in force only with that one)
    required:  the InputError text when effects that require this one are listed without it;
               ``{src}``, ``{where}`` and ``{listed}`` (those effects) are filled in
    """

    name: str
    level: str
    term: str
    needs: Callable | None = None
    missing: str = ""
    flag: str | None = None
    field: str | None = None
    request: str | None = None
    detail: Callable | None = None
    unlisted: str = ""
    requires: str | None = None
    required: str = ""

    def why(self, listed: bool, bf=None) -> str:
        """The plan's reason for requesting (``listed``) or not requesting what this effect asks for."""
        if not listed:
            return self.unlisted or f"{self.name} not listed"
        return f"effect {self.name}" + (f" ({self.detail(bf)})" if self.detail is not None else "")


TABLE: dict[str, Effect] = {e.name: e for e in (
    Effect("flexibility", BODY, term="flexible", request="modes",
           unlisted="flexibility not listed: mass properties only, the body moves rigidly",
           required="{src}: {where}: effects {listed} need 'flexibility' on the body (a body without it moves "
                    "rigidly); add 'flexibility' or drop them"),
    Effect("geometric_stiffening", BODY, term="geometric_stiffening", requires="flexibility",
           needs=lambda bf: bf.geometric_stiffness,
           missing="{src}: effect 'geometric_stiffening' on {where}: body file '{arg}' does not ask for geometric "
                   "stiffness; add geometric_stiffness = true under [options] there, or "
                   "set = {{\"options.geometric_stiffness\" = true}} in [{where}], or drop the effect",
           flag="options.geometric_stiffness", field="geometric_stiffness", request="geometric stiffness"),
    Effect("second_order", BODY, term="second_order", requires="flexibility",
           needs=lambda bf: bf.second_order,
           missing="{src}: effect 'second_order' on {where}: body file '{arg}' does not ask for second-order "
                   "terms; add second_order = true under [options] there, or "
                   "set = {{\"options.second_order\" = true}} in [{where}], or drop the effect",
           flag="options.second_order", field="second_order", request="second-order terms"),
    Effect("structural_damping", BODY, term="damping", requires="flexibility",
           needs=lambda bf: bf.damping.type != "none",
           missing="{src}: effect 'structural_damping' on {where}: body file '{arg}' defines no damping; "
                   "add damping = {{type = \"modal\", ratio = 0.005}} under [options] there, or drop the effect",
           request="damping", detail=lambda bf: bf.damping.type),
    Effect("gravity", SCENE, term="gravity", needs=lambda gravity: gravity is not None,
           missing="{src}: scene.effects lists 'gravity' but no gravity vector is given; add "
                   "gravity = [0.0, 0.0, -9.81] (m/s²) or remove 'gravity' from effects"),
)}

EFFECTS = tuple(TABLE)
BODY_EFFECTS = tuple(n for n, e in TABLE.items() if e.level == BODY)

__all__ = ["BODY", "BODY_EFFECTS", "EFFECTS", "SCENE", "TABLE", "Effect", "body_effects", "body_terms",
           "check_body", "check_scene", "flags", "requested_body_file", "requests", "system_terms"]


def body_effects(scene_effects) -> tuple[str, ...]:
    """The body-level effects among the scene's (what a flexible body without its own ``effects`` takes)."""
    return tuple(e for e in scene_effects if TABLE[e].level == BODY)


def check_scene(src: str, effects, gravity) -> None:
    """Every scene-level effect listed has the scene data it needs (gravity: a gravity vector)."""
    for name, e in TABLE.items():
        if name in effects and e.level == SCENE and e.needs is not None and not e.needs(gravity):
            raise InputError(e.missing.format(src=src))


def check_body(src: str, where: str, arg: str, bf, effects) -> None:
    """The body's effects: each one's required effect is listed, and the body file ``bf`` asks for its data."""
    for name, e in TABLE.items():
        lacking = [x for x in effects if TABLE[x].requires == name]
        if lacking and name not in effects:
            raise InputError(e.required.format(src=src, where=where, listed=", ".join(lacking)))
    for name, e in TABLE.items():
        if name in effects and e.level == BODY and e.needs is not None and not e.needs(bf):
            raise InputError(e.missing.format(src=src, where=where, arg=arg))


def flags(effects) -> dict:
    """{body-file key: listed}: the flags the plan sets, true only while the effect that reads them is listed."""
    return {e.flag: name in effects for name, e in TABLE.items() if e.flag is not None}


def requested_body_file(bf, effects):
    """The BodyFile ``bf`` with its flags set as ``flags(effects)`` sets them (what the reduction computes)."""
    return dataclasses.replace(bf, **{e.field: name in effects for name, e in TABLE.items() if e.flag is not None})


def requests(effects, bf) -> dict:
    """{what: (requested, why)} per body effect in table order: the plan's lines for a flexible body."""
    return {e.request: (name in effects, e.why(name in effects, bf))
            for name, e in TABLE.items() if e.level == BODY}


def _in_force(name: str, effects) -> bool:
    e = TABLE[name]
    return name in effects and (e.requires is None or e.requires in effects)


def body_terms(effects) -> dict:
    """The keywords of multibody.flexible_body the body's ``effects`` switch on ({term: bool})."""
    return {e.term: _in_force(name, effects) for name, e in TABLE.items() if e.level == BODY}


def system_terms(effects, gravity) -> dict:
    """The keywords of multibody.System the scene's ``effects`` switch on (gravity: the vector, or None)."""
    values = {"gravity": gravity}
    return {e.term: (values[e.term] if _in_force(name, effects) else None)
            for name, e in TABLE.items() if e.level == SCENE}
