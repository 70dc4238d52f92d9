"""The plan of a scene: which artifacts its effects need, each keyed by a content hash of its inputs.

For each flexible body: the mesh (keyed by meshes.registry.mesh_hash of the body file's mesh
specification, the hash `nomo reduce` records in the modal data file) and the modal data file (keyed
by the body file text, the scene's overrides of it — mode set, `set` keys, and what the effects
request (scenes/effects.py) — the mesh key and nomo's schema versions). The body files are the ones
the scene read (FlexibleBody.resolved): nothing is read again. A changed input changes only the
keys of what depends on it; bodies with equal inputs (six panels from one body file) share one
artifact. A mesh is cached when ``<cache>/<hash>.msh`` exists; modal data when ``<cache>/<hash>.h5``
opens and carries that content hash inside (its ``cache_key`` attribute): a truncated, corrupt or
foreign entry is "bad" and is recomputed with a warning. See docs/scenes.md.
"""
from __future__ import annotations

import hashlib
import json
import os
import shlex
from dataclasses import dataclass, field

from core.errors import InputError
from scenes import effects as _effects
from scenes.scene import DEFAULT_MODES, SCENE_SCHEMA_VERSION, Scene

PLAN_SCHEMA = f"nomo-plan/{SCENE_SCHEMA_VERSION}"
HASH_CHARS = 16


@dataclass(frozen=True)
class Artifact:
    """One artifact of the plan: what it is, its content hash, where the cache keeps it, whether it is there."""

    kind: str                   # "mesh" | "modal_data"
    hash: str
    path: str                   # where the cache keeps it
    cached: bool
    command: str | None = None  # how to compute it (None: made by another artifact's command)
    bad: str | None = None      # why a file at ``path`` is not trusted (truncated, corrupt, other inputs)


@dataclass(frozen=True)
class BodyPlan:
    """What one body needs: for a flexible body, its requests, the body-file overrides and its two artifacts.

    resolved: the BodyFile the modal data is computed from (the scene's, with the effects' flags set).
    """

    body: str
    kind: str                   # "rigid" | "flexible"
    body_file: str | None = None
    mode_set: str | None = None
    modes_label: str = ""
    requests: dict = field(default_factory=dict)   # artifact part -> (requested: bool, why: str)
    overrides: dict = field(default_factory=dict)  # body-file overrides passed to `nomo reduce --set`
    mesh: Artifact | None = None
    modal_data: Artifact | None = None
    resolved: object = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Plan:
    """The plan of a scene (with a variant): its effects and every body's artifacts."""

    scene: str
    variant: str | None
    cache: str
    effects: tuple[str, ...]
    bodies: tuple[BodyPlan, ...]

    def to_json(self) -> dict:
        """The plan as a JSON-ready dict (schema nomo-plan/1; docs/scenes.md)."""
        def art(a):
            return None if a is None else {"kind": a.kind, "hash": a.hash, "path": a.path, "cached": a.cached,
                                           "command": a.command, "bad": a.bad}
        return {"schema": PLAN_SCHEMA, "scene": self.scene, "variant": self.variant, "cache": self.cache,
                "effects": list(self.effects),
                "bodies": [{"body": b.body, "kind": b.kind, "body_file": b.body_file, "mode_set": b.mode_set,
                            "modes": b.modes_label,
                            "requests": {k: {"requested": r, "why": w} for k, (r, w) in b.requests.items()},
                            "overrides": b.overrides, "mesh": art(b.mesh), "modal_data": art(b.modal_data)}
                           for b in self.bodies],
                "to_compute": self.to_compute}

    @property
    def to_compute(self) -> list[str]:
        """The distinct modal data hashes not in the cache, sorted."""
        return sorted({b.modal_data.hash for b in self.bodies if b.modal_data is not None and not b.modal_data.cached})


def content_hash(obj) -> str:
    """sha256 (first 16 hex digits) of a canonical JSON form of ``obj``."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()[:HASH_CHARS]


def default_cache(scene_path: str) -> str:
    """The cache folder of a scene unless one is given: .nomo-cache/ beside the scene file."""
    return os.path.join(os.path.dirname(os.path.abspath(scene_path)), ".nomo-cache")


def toml_value(v) -> str:
    """An inline TOML value (for `--set key=value` on the command line)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def _modes_label(r) -> str:
    if r.recipe == "F":
        return f"recipe F (ω_a = {r.omega_a_hz:g} Hz)"
    parts = []
    if r.eigen and r.select is not None:
        s = r.select
        parts.append(f"{s.count} of {r.eigen} em by participation" if s.count is not None
                     else f"em of {r.eigen} with participation >= {s.threshold:g}")
    elif r.eigen:
        parts.append(f"{r.eigen} em")
    if r.frm:
        nf = f"frm at {len(r.frm)} interfaces"
        if r.omega_max_hz is not None:
            nf += f" ≤ {r.omega_max_hz:g} Hz"
        parts.append(nf)
    if r.modal_derivatives:
        parts.append(f"{r.modal_derivatives} md")
    return " + ".join(parts)


def file_text(path: str) -> str:
    """The text of an input file (for content hashes)."""
    with open(path, encoding="utf-8") as f:
        return f.read()


def modal_data_key(bf, overrides: dict) -> tuple[str, str]:
    """(mesh key, modal data key) of the reduction of body file ``bf`` with ``overrides`` applied.

    The modal data key hashes what the reduction reads: the body file's text, the overrides, the
    mesh key, the load cases of a participation selection, and the schema versions. The plan and
    the studies key their caches by it.
    """
    from meshes.registry import mesh_hash
    from reduction.modal_data import SCHEMA as MODAL_SCHEMA

    mesh_key = mesh_hash(bf.case.mesh, where=f"{bf.source}: [mesh]")[0][:HASH_CHARS]
    inputs = {"schema": PLAN_SCHEMA, "modal_schema": MODAL_SCHEMA, "artifact": "modal_data",
              "body_file": bf.text, "overrides": overrides, "mesh": mesh_key}
    if bf.recipe.select is not None:      # the load cases of a participation selection are inputs too
        inputs["selection_cases"] = [file_text(p) for p in bf.recipe.select.cases]
        if bf.recipe.select.load_sets:    # inline or from a loads file: the numbers themselves
            inputs["selection_loads"] = [ls.as_table() for ls in bf.recipe.select.load_sets]
    return mesh_key, content_hash(inputs)


def cache_entry_state(path: str, key: str) -> tuple[str, str]:
    """("hit" | "missing" | "bad", why) of the modal data cache entry ``path`` for content hash ``key``."""
    if not os.path.exists(path):
        return "missing", "not in the cache"
    from reduction.modal_data import cache_entry_state as verify

    return verify(path, key)


def make_plan(scene: Scene, variant: str | None = None, cache: str | None = None) -> Plan:
    """The artifacts ``scene`` (with ``variant``'s mode sets) needs and which of them are in ``cache``."""
    sc = scene.with_variant(variant)
    cache = os.path.abspath(cache or default_cache(scene.source))
    if os.path.exists(cache) and not os.path.isdir(cache):
        raise InputError(f"cache '{cache}' is a file, not a folder; give a folder with --cache DIR (default: "
                         f".nomo-cache/ beside the scene)")
    out = []
    for name, b in sc.bodies.items():
        if b.kind == "rigid":
            out.append(BodyPlan(name, "rigid", requests={}))
            continue
        eff = b.effects
        over = dict(b.overrides)
        if b.modes != DEFAULT_MODES:
            over["modes"] = dict(sc.mode_sets[b.modes])
        # Only what an effect asks for is computed; the body file's own flags are switched off otherwise.
        over.update(_effects.flags(eff))
        bf = _effects.requested_body_file(b.resolved_file, eff)
        requests = _effects.requests(eff, bf)
        mesh_key, modal_key = modal_data_key(bf, over)
        mesh_path = os.path.join(cache, f"{mesh_key}.msh")
        modal_path = os.path.join(cache, f"{modal_key}.h5")
        state, why = cache_entry_state(modal_path, modal_key)
        cmd = ["nomo", "reduce", os.path.relpath(b.body_file), "-o", os.path.relpath(modal_path)]
        for k, v in over.items():
            cmd += ["--set", f"{k}={toml_value(v)}"]
        out.append(BodyPlan(name, "flexible", b.body_file_arg, b.modes, _modes_label(bf.recipe), requests, over,
                            Artifact("mesh", mesh_key, mesh_path, os.path.isfile(mesh_path)),
                            Artifact("modal_data", modal_key, modal_path, state == "hit",
                                     " ".join(shlex.quote(c) for c in cmd), why if state == "bad" else None),
                            resolved=bf))
    return Plan(scene.source, variant, cache, sc.effects, tuple(out))


def format_plan(plan: Plan) -> str:
    """The plan as a readable table, one block per body; shared artifacts are computed once."""
    lines = [f"scene {plan.scene}" + (f"  variant {plan.variant}" if plan.variant else ""),
             f"effects: {', '.join(plan.effects) or 'none'}",
             f"cache: {plan.cache}", ""]
    width = max(len(b.body) for b in plan.bodies)
    first_seen = {}
    for b in plan.bodies:
        if b.kind == "rigid":
            lines.append(f"{b.body:<{width}}  rigid (mass properties from the scene)  nothing to compute")
            continue
        lines.append(f"{b.body:<{width}}  {os.path.basename(b.body_file)} + {b.modes_label}"
                     f"  (mode set {b.mode_set})")
        for part, (req, why) in b.requests.items():
            lines.append(f"{'':<{width}}    {part}: {'requested' if req else 'not requested'} ({why})")
        m = b.modal_data
        mesh_state = ("cached" if b.mesh.cached else "not needed (the modal data is cached)" if m.cached
                      else "built by nomo reduce")
        lines.append(f"{'':<{width}}    mesh {b.mesh.hash}: {mesh_state}")
        if m.hash in first_seen:
            lines.append(f"{'':<{width}}    modal data {m.hash}: same as {first_seen[m.hash]}")
        elif m.cached:
            lines.append(f"{'':<{width}}    modal data {m.hash}: cache: hit ({m.path})")
        elif m.bad:
            lines.append(f"{'':<{width}}    modal data {m.hash}: cache: bad ({m.bad}); recomputed -> {m.command}")
        else:
            lines.append(f"{'':<{width}}    modal data {m.hash}: cache: missing -> {m.command}")
        first_seen.setdefault(m.hash, b.body)
    todo = plan.to_compute
    lines += ["", f"to compute: {len(todo)} modal data file(s)" if todo else "everything is cached"]
    return "\n".join(lines)
