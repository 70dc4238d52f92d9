"""Study files (TOML): one reference, many model variants, the outputs they are compared on.

    title = "anti-roll bar, static load cases"
    [reference]
    cases = ["../reference/antiroll_bar_lc3.toml"]   # nomo reference case files (relative to this file);
                                                     # each case's own [analysis] is the reference model
    [outputs]
    points = ["p20"]                                 # interface motions compared (ux uy uz rx ry rz)
    [variants.A]
    kind = "nodal"
    analysis = "linear_static"                       # the case with this [analysis] type
    [variants."15 em-pf"]
    kind = "modal"
    body = "../bodies/antiroll_bar.toml"             # a body file (relative to this file)
    modes = { eigen = 30, select = { count = 15, cases = ["../reference/antiroll_bar_lc2.toml"], points = ["p20"] } }
    set = { "mesh.size" = 0.004 }                    # optional body-file overrides

A static study compares the interface motions of each case's static solution: nodal variants
re-run the case with another analysis type; modal variants reduce the body once and solve each
case on the reduced body (multibody.statics.modal_static). Everything is checked here, before any
work, with errors that name the file, the key, the value and the fix; parsing needs neither PETSc
nor DOLFINx. docs/studies.md documents the schema.

A static study's modal variant may instead give ``scenes`` (one quasi-static scene per case: the
case's supports as joints, its loads raised and then held): each case is then run through the
integrator with the variant's modes, overrides and ``effects`` (geometric stiffening, second-order
terms), its end state compared once the run shows it has settled ([outputs] settle).

A **transient study** has transient reference cases (one case: the scene models it) and compares
time histories of the points' motions: [reference] set = {"analysis.nonlinear" = true} makes the
case's linear transient a geometrically nonlinear reference; nodal variants re-run the case with
analysis = "transient" and their overrides; modal variants run a scene (``scene``, whose one
flexible body is the case's body) through the integrator with the variant's [modes], body-file
overrides, ``effects`` and step ``dt``, over the reference's time window ([outputs] t_end).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

from core.errors import InputError
from core.input_checks import known_keys, read_toml

__all__ = ["NODAL_ANALYSES", "TRANSIENT_ANALYSES", "Study", "Variant", "load_study", "parse_study"]

TOP_KEYS = ("title", "reference", "outputs", "variants", "target")
NODAL_ANALYSES = ("linear_static", "prestressed", "nonlinear_static")
TRANSIENT_ANALYSES = ("transient",)
KINDS = ("nodal", "modal")
NODAL_KEYS = ("kind", "analysis", "set")
MODAL_KEYS = ("kind", "body", "modes", "set", "paper_error_percent")
SCENE_MODAL_KEYS = ("kind", "scene", "modes", "set", "effects", "dt", "paper_error_percent")
QUASI_STATIC_KEYS = ("kind", "scenes", "modes", "set", "effects", "paper_error_percent")
#: [outputs] settle of a static study: the last ``window`` s of each quasi-static run, over which the points'
#: motion may change by at most ``tolerance`` (a fraction of the end state's, as the vector errors) — the
#: evidence that the run's end state is the static equilibrium
SETTLE_DEFAULTS = {"window": 0.1, "tolerance": 1e-4}


@dataclass(frozen=True)
class Variant:
    """One model variant of a study.

    kind:      "nodal" (the case re-run with ``analysis``) or "modal" (``body`` reduced, then solved)
    analysis:  nodal: the [analysis] type it runs
    body:      modal, static study: the body file (absolute path)
    overrides: nodal: case-file overrides; modal: body-file overrides, ``modes`` included as "modes"
    scene:     modal, transient study: the scene file it simulates (absolute path)
    scene_overrides: modal, transient study or quasi-static: the scene values it sets ({dotted key: value}:
               effects, solver.dt)
    scenes:    modal, static study: the quasi-static scenes, one per reference case (absolute paths; () for a
               modal static solve of ``body``)
    paper_error: the largest |error| in % the paper's Table 3 gives for this mode set (None: not in the paper)
    """

    name: str
    kind: str
    analysis: str | None = None
    body: str | None = None
    overrides: dict = field(default_factory=dict)
    scene: str | None = None
    scene_overrides: dict = field(default_factory=dict)
    paper_error: float | None = None
    scene_variant: str | None = None      # scene study: the scene's [variants.NAME] it runs (None: as written)
    scenes: tuple = ()                    # modal, static study: one quasi-static scene per case (absolute paths)


@dataclass(frozen=True)
class Study:
    """A validated study file: the reference cases, the compared points, the variants in file order."""

    source: str
    title: str
    cases: tuple[str, ...]            # absolute paths of the reference case files
    points: tuple[str, ...]
    variants: tuple[Variant, ...]
    text: str = field(default="", repr=False)
    kind: str = "static"              # "static" | "transient" (from the cases' analyses)
    reference_overrides: dict = field(default_factory=dict)   # [reference] set: the reference's case overrides
    t_end: float | None = None        # transient: the compared time window (s; None: the case's own)
    target_speedup: float | None = None   # [target] speedup: the best modal variant's per-run speed-up asked for
    scene: str | None = None          # scene study: the scene file every run simulates
    levels: tuple = ()                # scene study: the reference's refinement levels (Variants), coarse to fine
    tolerance: float | None = None    # scene study: the change between two levels that counts as converged
    scene_outputs: dict = field(default_factory=dict)   # scene study: markers, latch_times, cable_forces, hinge_spread
    settle: dict = field(default_factory=lambda: dict(SETTLE_DEFAULTS))   # static study: quasi-static runs' settling
    loads_at: tuple = ()              # scene study: times (s) whose interface loads the reference measures, for
                                      # the variants' select.loads = "measured" (scenes.study.measured_loads)

    def without_variants(self) -> "Study":
        """The study with its reference only (``--reference-only``: a batch job's first step)."""
        return dataclasses.replace(self, variants=())

    def only(self, names) -> "Study":
        """The study with the named variants only (``--only``); unknown names are an InputError."""
        names = list(names or ())
        if not names:
            return self
        known = [v.name for v in self.variants]
        for n in names:
            if n not in known:
                raise InputError(f"--only {n!r}: {self.source} has no variant of that name (variants: {', '.join(known)})")
        return dataclasses.replace(self, variants=tuple(v for v in self.variants if v.name in names))


def load_study(path: str) -> Study:
    """Read and validate a study file (every case and body file it names is read and checked too)."""
    raw, text = read_toml(path, "study file")
    return parse_study(raw, source=path, text=text)


def _number(src, where, key, value, *, positive=True) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0):
        raise InputError(f"{src}: {where} {key} = {value!r}: must be a finite number" + (" > 0" if positive else ""))
    return float(value)


def _overrides(src, where, t, key="set") -> dict:
    sets = t.get(key, {})
    if not isinstance(sets, dict):
        raise InputError(f"{src}: {where} {key} = {sets!r}: give a table of overrides, e.g. "
                         f"{key} = {{\"mesh.size\" = 0.01}}")
    return dict(sets)


def parse_study(raw: dict, source: str = "study", text: str = "") -> Study:
    """Validate the parsed TOML ``raw`` of a study file; paths are relative to ``source``'s folder."""
    from reduction.body_file import load_body_file
    from reference.case import load_case

    src = source
    known_keys(src, raw, TOP_KEYS, "the top level")
    base = os.path.dirname(os.path.abspath(src))
    ref = raw.get("reference")
    if not isinstance(ref, dict):
        raise InputError(f"{src}: missing [reference] table: give cases = [\"CASE.toml\", ...], the nomo reference "
                         "case files whose analyses are the reference")
    if "scene" in ref:
        return _parse_scene_study(raw, src, base, text)
    known_keys(src, ref, ("cases", "set"), "[reference]")
    ref_over = _overrides(src, "[reference]", ref)
    cases_arg = ref.get("cases")
    if not isinstance(cases_arg, list) or not cases_arg or not all(isinstance(c, str) for c in cases_arg):
        raise InputError(f"{src}: reference.cases = {cases_arg!r}: give a list of case files (relative to the study "
                         "file), e.g. cases = [\"../reference/antiroll_bar_lc3.toml\"]")
    cases, parsed = [], []
    for c in cases_arg:
        path = os.path.normpath(os.path.join(base, c))
        try:
            case = load_case(path, ref_over)
        except InputError as exc:
            raise InputError(f"{src}: reference.cases names '{c}'" + (" (with [reference] set)" if ref_over else "")
                             + f": {exc}") from None
        if case.analysis not in NODAL_ANALYSES + TRANSIENT_ANALYSES:
            raise InputError(f"{src}: reference.cases names '{c}', whose analysis is {case.analysis!r}; a study "
                             f"compares static solutions ({', '.join(NODAL_ANALYSES)}) or transient histories "
                             "(transient)")
        cases.append(path)
        parsed.append((c, case))
    transient = [c for c, case in parsed if case.analysis in TRANSIENT_ANALYSES]
    if transient and len(transient) != len(parsed):
        raise InputError(f"{src}: reference.cases mixes transient ({', '.join(transient)}) and static cases; a study "
                         "is either static or transient: give them in two studies")
    kind = "transient" if transient else "static"
    if kind == "transient" and len(parsed) != 1:
        raise InputError(f"{src}: reference.cases = {cases_arg}: a transient study compares one case (its modal "
                         "variants simulate one scene of it); give one case, or one study per case")
    analyses = TRANSIENT_ANALYSES if kind == "transient" else NODAL_ANALYSES
    out = raw.get("outputs")
    if not isinstance(out, dict):
        raise InputError(f"{src}: missing [outputs] table: give points = [\"INTERFACE\", ...], the interfaces whose "
                         "motions are compared")
    known_keys(src, out, ("points", "t_end", "settle"), "[outputs]")
    points = out.get("points")
    if not isinstance(points, list) or not points or not all(isinstance(p, str) for p in points):
        raise InputError(f"{src}: outputs.points = {points!r}: give a list of interface names, e.g. points = [\"p20\"]")
    if len(set(points)) != len(points):
        raise InputError(f"{src}: outputs.points = {points}: an interface is named twice")
    for c, case in parsed:
        for p in points:
            if p not in case.interfaces:
                raise InputError(f"{src}: outputs.points names '{p}', which case '{c}' does not define "
                                 f"(interfaces: {', '.join(case.interfaces)})")
    t_end = None
    if "t_end" in out:
        if kind != "transient":
            raise InputError(f"{src}: outputs.t_end is the time window of a transient study; the cases here are "
                             "static: remove it")
        t_end = _number(src, "[outputs]", "t_end", out["t_end"])
        case_t = parsed[0][1].options.get("t_end")
        if isinstance(case_t, (int, float)) and t_end > case_t * (1 + 1e-12):
            raise InputError(f"{src}: outputs.t_end = {t_end} s is after the case's t_end = {case_t} s; give at "
                             "most the case's (the window is cut from it)")
    settle = _settle(src, out, kind)
    window = {"analysis.t_end": t_end} if t_end is not None else {}
    if window:
        for c, _ in parsed:
            load_case(os.path.normpath(os.path.join(base, c)), {**ref_over, **window})
    target = raw.get("target", {})
    if not isinstance(target, dict):
        raise InputError(f"{src}: target = {target!r}: give a table, e.g. [target] speedup = 100.0")
    known_keys(src, target, ("speedup",), "[target]")
    speedup = _number(src, "[target]", "speedup", target["speedup"]) if "speedup" in target else None
    if speedup is not None and kind != "transient":
        raise InputError(f"{src}: [target] speedup is the per-run speed-up of a transient study's best modal "
                         "variant over its reference; this study is static: remove it")
    table = raw.get("variants")
    if not isinstance(table, dict) or not table:
        raise InputError(f"{src}: no [variants.NAME] tables: give at least one, e.g. [variants.A] kind = \"nodal\", "
                         f"analysis = \"{analyses[0]}\"")
    variants = []
    for name, t in table.items():
        where = f"[variants.{name}]" if name.isidentifier() else f'[variants."{name}"]'
        if not isinstance(t, dict):
            raise InputError(f"{src}: {where} must be a table with kind = \"nodal\" or \"modal\"")
        vkind = t.get("kind")
        if vkind not in KINDS:
            raise InputError(f"{src}: {where} kind = {vkind!r}: must be \"nodal\" (the case re-run with another "
                             "analysis) or \"modal\" (a body file reduced, then solved)")
        sets = _overrides(src, where, t)
        if vkind == "nodal":
            known_keys(src, t, NODAL_KEYS, where)
            analysis = t.get("analysis")
            if analysis not in analyses:
                raise InputError(f"{src}: {where} analysis = {analysis!r}: must be one of {', '.join(analyses)} "
                                 f"(a {kind} study)")
            over = {"analysis.type": analysis, **sets}
            for c, _ in parsed:
                try:
                    load_case(os.path.normpath(os.path.join(base, c)), {**over, **window})
                except InputError as exc:
                    raise InputError(f"{src}: {where} on case '{c}': {exc}") from None
            variants.append(Variant(name, "nodal", analysis=analysis, overrides=over))
            continue
        over = dict(sets)
        if "modes" in t:
            if not isinstance(t["modes"], dict):
                raise InputError(f"{src}: {where} modes = {t['modes']!r}: give the body file's [modes] keys as a "
                                 "table, e.g. modes = {eigen = 10}")
            over["modes"] = dict(t["modes"])
        paper = (_number(src, where, "paper_error_percent", t["paper_error_percent"])
                 if "paper_error_percent" in t else None)
        if kind == "transient":
            variants.append(_scene_variant(src, base, where, name, t, over, paper, parsed[0], points))
            continue
        if "scenes" in t:
            variants.append(_quasi_static_variant(src, base, where, name, t, over, paper, parsed, points, settle))
            continue
        known_keys(src, t, MODAL_KEYS, where)
        body = t.get("body")
        if not isinstance(body, str):
            raise InputError(f"{src}: {where} needs body = \"BODY.toml\", the body file to reduce (relative to the "
                             "study file)")
        body_path = os.path.normpath(os.path.join(base, body))
        try:
            bf = load_body_file(body_path, over)
        except InputError as exc:
            raise InputError(f"{src}: {where} body '{body}': {exc}") from None
        _check_body_fits(src, where, f"body '{body}'", bf, parsed, points)
        variants.append(Variant(name, "modal", body=body_path, overrides=over, paper_error=paper))
    title = str(raw.get("title", os.path.splitext(os.path.basename(src))[0]))
    return Study(src, title, tuple(cases), tuple(points), tuple(variants), text, kind, ref_over, t_end, speedup,
                 settle=settle)


def _settle(src, out, kind) -> dict:
    """[outputs] settle = {window = s, tolerance = fraction} of a static study (defaults SETTLE_DEFAULTS)."""
    arg = out.get("settle", {})
    if arg and kind != "static":
        raise InputError(f"{src}: outputs.settle is the settling check of a static study's quasi-static runs; this "
                         "study is transient: remove it")
    if not isinstance(arg, dict):
        raise InputError(f"{src}: outputs.settle = {arg!r}: give a table, e.g. settle = {{window = 0.1, tolerance = "
                         "1e-4}} (the last window s of each quasi-static run may change the points' motion by at "
                         "most tolerance of the end state's)")
    known_keys(src, arg, tuple(SETTLE_DEFAULTS), "outputs.settle")
    return {k: _number(src, "outputs.settle", k, arg.get(k, d)) for k, d in SETTLE_DEFAULTS.items()}


def _quasi_static_variant(src, base, where, name, t, body_over, paper, parsed, points, settle) -> Variant:
    """A static study's modal variant run as quasi-static scenes: ``scenes``, one per reference case, in order.

    Each scene models its case (the case's supports as joints, its loads as point forces that rise
    and are then held); the variant's modes and body-file overrides go to the scene's one flexible
    body, ``effects`` replace the scene's. Checked here: every scene reads with those overrides, has
    one flexible body whose interfaces fit its case, lasts longer than the settle window, and holds
    its loads constant over that window (a load still changing there is no static load case).
    """

    known_keys(src, t, QUASI_STATIC_KEYS, where)
    arg = t["scenes"]
    if (not isinstance(arg, list) or len(arg) != len(parsed) or not all(isinstance(x, str) for x in arg)):
        raise InputError(f"{src}: {where} scenes = {arg!r}: give one quasi-static scene file per reference case, in "
                         f"the order of reference.cases ({', '.join(c for c, _ in parsed)}), relative to the study "
                         "file")
    scene_over = {}
    if "effects" in t:
        eff = t["effects"]
        if not isinstance(eff, list) or not all(isinstance(e, str) for e in eff):
            raise InputError(f"{src}: {where} effects = {eff!r}: give the scenes' effects as a list, e.g. "
                             "[\"flexibility\", \"geometric_stiffening\"]")
        scene_over["scene.effects"] = list(eff)
    paths, body_file = [], None
    for arg_k, case_entry in zip(arg, parsed):
        path = os.path.normpath(os.path.join(base, arg_k))
        if not os.path.isfile(path):
            raise InputError(f"{src}: {where} scenes names '{arg_k}', which does not exist (resolved: {path})")
        sc, body = _the_flexible_body(src, where, arg_k, path, scene_over, body_over, "static")
        _check_body_fits(src, where, f"the body file of scene '{arg_k}' body '{body.name}'", body.resolved_file,
                         [case_entry], points)
        if body_file is not None and body.body_file != body_file:
            raise InputError(f"{src}: {where} scenes use different body files ({body_file}, {body.body_file}); a "
                             "variant is one reduced body: give scenes of the same body file")
        body_file = body.body_file
        t_end = float(sc.t_end)
        if not t_end > settle["window"]:
            raise InputError(f"{src}: {where} scene '{arg_k}' ends at t_end = {t_end:g} s, within the settle window "
                             f"of {settle['window']:g} s (outputs.settle.window); give the scene a longer hold, or a "
                             "shorter window")
        for f in sc.forces:
            if f.type != "point_force":
                continue
            tf = f.params["time"]
            held = tf["type"] == "constant" or (tf["type"] != "sine" and tf["duration"] <= t_end - settle["window"])
            if not held:
                raise InputError(f"{src}: {where} scene '{arg_k}': force '{f.name}' (time {tf}) is not constant over "
                                 f"the settle window (the last {settle['window']:g} s before t_end = {t_end:g} s); a "
                                 "quasi-static run raises its loads and then holds them: give time = {type = "
                                 "\"smooth_step\", duration = s} ending before the window")
        paths.append(path)
    return Variant(name, "modal", body=body_file, overrides=body_over, scene_overrides=scene_over, paper_error=paper,
                   scenes=tuple(paths))


def _the_flexible_body(src, where, name, path, scene_over, body_over, kind):
    """(the scene at ``path`` read with the variant's overrides, its one flexible body), or the error that
    names the scene and says why a ``kind`` study needs exactly one."""
    from scenes.simulate import load_scene_with

    try:
        sc = load_scene_with(path, scene_over, body_over)
    except InputError as exc:
        raise InputError(f"{src}: {where} scene '{name}': {exc}") from None
    flexible = [b for b in sc.bodies.values() if b.kind == "flexible"]
    if len(flexible) != 1:
        raise InputError(f"{src}: {where} scene '{name}' has {len(flexible)} flexible bodies; a {kind} study "
                         "compares the points of one flexible body: give a scene with exactly one")
    return sc, flexible[0]


def _check_body_fits(src, where, what, bf, parsed, points) -> None:
    """The cases' supports are interface supports and act, like their loads and the points, on ``bf``'s interfaces."""
    for c, case in parsed:
        for s in case.supports:
            if s.kind != "interface":
                raise InputError(f"{src}: {where}: case '{c}' holds '{s.interface}' by a Dirichlet support (every "
                                 "node of the patch), which a reduced body cannot represent; give that support "
                                 "kind = \"interface\" in the case (the patch's rigid fit) for a modal study")
        for n in sorted(case.acted_on | set(points)):
            mine, theirs = bf.case.interfaces.get(n), case.interfaces[n]
            if not theirs.same_place(mine):
                raise InputError(f"{src}: {where}: case '{c}' uses interface '{n}' (surface '{theirs.surface}'), "
                                 f"which {what} "
                                 + ("does not define" if mine is None else f"defines as surface '{mine.surface}'")
                                 + "; the case's supports and loads act on the body's interfaces by name")


def _scene_variant(src, base, where, name, t, body_over, paper, case_entry, points) -> Variant:
    """A transient study's modal variant: the scene, its one flexible body reduced with the variant's modes."""

    known_keys(src, t, SCENE_MODAL_KEYS, where)
    scene = t.get("scene")
    if not isinstance(scene, str):
        raise InputError(f"{src}: {where} needs scene = \"SCENE.toml\", the scene (relative to the study file) that "
                         "models the case with the body as a flexible body; the variant's modes replace its mode set")
    scene_path = os.path.normpath(os.path.join(base, scene))
    if not os.path.isfile(scene_path):
        raise InputError(f"{src}: {where} scene = '{scene}' does not exist (resolved: {scene_path})")
    scene_over = {}
    if "effects" in t:
        eff = t["effects"]
        if not isinstance(eff, list) or not all(isinstance(e, str) for e in eff):
            raise InputError(f"{src}: {where} effects = {eff!r}: give the scene's effects as a list, e.g. "
                             "[\"flexibility\", \"geometric_stiffening\"]")
        scene_over["scene.effects"] = list(eff)
    if "dt" in t:
        scene_over["solver.dt"] = _number(src, where, "dt", t["dt"])
        scene_over["output.dt"] = scene_over["solver.dt"]
    _, body = _the_flexible_body(src, where, scene, scene_path, scene_over, body_over, "transient")
    _check_body_fits(src, where, f"the body file of scene body '{body.name}'", body.resolved_file, [case_entry], points)
    return Variant(name, "modal", body=body.body_file, overrides=body_over, scene=scene_path,
                   scene_overrides=scene_over, paper_error=paper)


SCENE_REFERENCE_KEYS = ("scene", "levels", "tolerance", "loads_at")
SCENE_OUTPUT_KEYS = ("markers", "latch_times", "cable_forces", "hinge_spread", "marker_motion")
#: [outputs] marker_motion: the markers' six components compared — their motion in the inertial frame since
#: t = 0, or their flexible displacement and rotation in the body frame (the deformation alone)
MARKER_MOTIONS = {"inertial": ("x", "y", "z", "rx", "ry", "rz"), "flexible": ("ex", "ey", "ez", "erx", "ery", "erz")}
SCENE_VARIANT_KEYS = ("kind", "variant", "dt", "set")


def _scene_run(src, where, name, t, scene_path, keys=SCENE_VARIANT_KEYS) -> Variant:
    """One run of a scene study's scene: a scene [variants.NAME], a step, scene overrides (checked here)."""
    from scenes.simulate import load_scene_with
    from scenes.study.measured_loads import measured_mode_sets, placeholder

    known_keys(src, t, keys, where)
    over = _overrides(src, where, t)
    # measured loads come from the reference's run: a placeholder load set stands in for the checks here
    check = placeholder(src, where, over) if measured_mode_sets(over) else over
    sv = t.get("variant")
    if sv is not None and not isinstance(sv, str):
        raise InputError(f"{src}: {where} variant = {sv!r}: give the name of one of the scene's [variants.NAME]")
    if "dt" in t:
        over["solver.dt"] = _number(src, where, "dt", t["dt"])
        try:
            out_dt = load_scene_with(scene_path, {k: x for k, x in check.items() if k != "solver.dt"}).output["dt"]
        except InputError as exc:
            raise InputError(f"{src}: {where}: {exc}") from None
        if over["solver.dt"] > out_dt:          # the outputs are taken at steps: no finer than the step
            over["output.dt"] = check["output.dt"] = over["solver.dt"]
    try:
        load_scene_with(scene_path, check).with_variant(sv)
    except InputError as exc:
        raise InputError(f"{src}: {where}: {exc}") from None
    return Variant(name, "scene", scene=scene_path, scene_overrides=over, scene_variant=sv)


def _parse_scene_study(raw, src, base, text) -> Study:
    """A scene study: every run simulates one scene; the reference converges over refinement levels."""
    from scenes.simulate import load_scene_with

    ref = raw["reference"]
    known_keys(src, ref, SCENE_REFERENCE_KEYS, "[reference]")
    arg = ref["scene"]
    if not isinstance(arg, str):
        raise InputError(f"{src}: reference.scene = {arg!r}: give the scene file (relative to the study file)")
    scene_path = os.path.normpath(os.path.join(base, arg))
    if not os.path.isfile(scene_path):
        raise InputError(f"{src}: reference.scene = '{arg}' does not exist (resolved: {scene_path})")
    try:
        scene = load_scene_with(scene_path)
    except InputError as exc:
        raise InputError(f"{src}: reference.scene '{arg}': {exc}") from None
    levels = ref.get("levels")
    if not isinstance(levels, list) or len(levels) < 2 or not all(isinstance(x, dict) for x in levels):
        raise InputError(f"{src}: reference.levels = {levels!r}: give at least two runs, coarse to fine, e.g. "
                         "levels = [{variant = \"fine\", dt = 0.01}, {variant = \"finer\", dt = 0.005}]: the "
                         "reference is the first level whose outputs change less than the tolerance from the one "
                         "before")
    if "tolerance" not in ref:
        raise InputError(f"{src}: [reference] needs tolerance = TOL, the largest change of the compared outputs "
                         "between two levels (a fraction, as the variants' errors) that counts as converged")
    tol = _number(src, "[reference]", "tolerance", ref["tolerance"])
    runs = tuple(_scene_run(src, f"reference.levels[{k}]", f"reference level {k + 1}", lv, scene_path,
                            ("variant", "dt", "set"))
                 for k, lv in enumerate(levels))
    out = raw.get("outputs")
    if not isinstance(out, dict):
        raise InputError(f"{src}: missing [outputs] table: give markers = [\"BODY.MARKER\", ...] and/or "
                         "latch_times, cable_forces, hinge_spread = true")
    known_keys(src, out, SCENE_OUTPUT_KEYS, "[outputs]")
    markers = out.get("markers", [])
    if not isinstance(markers, list) or not all(isinstance(m, str) and "." in m for m in markers):
        raise InputError(f"{src}: outputs.markers = {markers!r}: give a list of \"body.marker\" names, e.g. "
                         "[\"panel6.centre\"]")
    for m in markers:
        body, marker = m.split(".", 1)
        b = scene.bodies.get(body)
        if b is None or marker not in b.interfaces:
            raise InputError(f"{src}: outputs.markers names '{m}', which scene '{arg}' does not have (bodies: "
                             f"{', '.join(scene.bodies)})")
    motion = out.get("marker_motion", "inertial")
    if motion not in MARKER_MOTIONS:
        raise InputError(f"{src}: outputs.marker_motion = {motion!r}: must be \"inertial\" (x y z rx ry rz: the "
                         "markers' motion since t = 0) or \"flexible\" (ex ey ez erx ery erz: their deformation in "
                         "the body frame)")
    flags = {}
    for key in SCENE_OUTPUT_KEYS[1:4]:
        v = out.get(key, False)
        if not isinstance(v, bool):
            raise InputError(f"{src}: outputs.{key} = {v!r}: must be true or false")
        flags[key] = v
    if not markers and not any(flags.values()):
        raise InputError(f"{src}: [outputs] compares nothing: give markers or latch_times / cable_forces / "
                         "hinge_spread = true")
    table = raw.get("variants")
    if not isinstance(table, dict) or not table:
        raise InputError(f"{src}: no [variants.NAME] tables: give at least one, e.g. [variants.m1] kind = \"scene\", "
                         "variant = \"yoke15_panel8\"")
    variants = []
    for name, t in table.items():
        where = f"[variants.{name}]" if name.isidentifier() else f'[variants."{name}"]'
        if not isinstance(t, dict) or t.get("kind") != "scene":
            raise InputError(f"{src}: {where} kind = {t.get('kind') if isinstance(t, dict) else t!r}: a scene "
                             "study's variants are kind = \"scene\" (a run of the reference's scene)")
        variants.append(_scene_run(src, where, name, t, scene_path))
    loads_at = _loads_at(src, ref, runs, variants)
    title = str(raw.get("title", os.path.splitext(os.path.basename(src))[0]))
    return Study(src, title, (), (), tuple(variants), text, "scene", scene=scene_path, levels=runs, tolerance=tol,
                 scene_outputs={"markers": tuple(markers), "quantities": MARKER_MOTIONS[motion], **flags},
                 loads_at=loads_at)


def _loads_at(src, ref, levels, variants) -> tuple:
    """[reference] loads_at: increasing times within every level's run, asked for iff a variant selects
    modes from the measured loads (and no level does: the reference cannot select from its own loads)."""
    from scenes.simulate import load_scene_with
    from scenes.study.measured_loads import measured_mode_sets, placeholder, users

    for lv in levels:
        if measured_mode_sets(lv.scene_overrides):
            raise InputError(f"{src}: {lv.name}: a mode set with select.loads = \"measured\" in the reference: its "
                             "loads are measured in the reference's own run; give the selection to a variant")
    asking = [v for v in variants if measured_mode_sets(v.scene_overrides)]
    if "loads_at" not in ref:
        if asking:
            raise InputError(f"{src}: variant '{asking[0].name}' selects modes from the measured interface loads "
                             "(select.loads = \"measured\"), but [reference] has no loads_at: give the times, e.g. "
                             "loads_at = [249.0, 500.0] (s; the static equilibria of the run)")
        return ()
    times = ref["loads_at"]
    if (not isinstance(times, list) or not times
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0
                       for x in times)
            or any(b <= a for a, b in zip(times, times[1:]))):
        raise InputError(f"{src}: reference.loads_at = {times!r}: give increasing times in s, each > 0, e.g. "
                         "[249.0, 500.0] (after the jump-out, before the motor starts; after the last latch)")
    if not asking:
        raise InputError(f"{src}: reference.loads_at = {times}: no variant selects modes from the measured loads; "
                         "give a variant a mode set with select = {count = N, loads = \"measured\", points = [...]} "
                         "or remove loads_at")
    for lv in levels:
        t_end = load_scene_with(lv.scene, lv.scene_overrides).t_end
        if times[-1] > t_end * (1 + 1e-12):
            raise InputError(f"{src}: reference.loads_at = {times}: {times[-1]} s is after the end of "
                             f"{lv.name}'s run (t_end = {t_end} s); give times within it")
    for v in asking:
        scene = load_scene_with(v.scene, placeholder(src, v.name, v.scene_overrides))
        for ms in measured_mode_sets(v.scene_overrides):
            if not users(scene, v.scene_variant, ms):
                raise InputError(f"{src}: variant '{v.name}': mode set '{ms}' selects from the measured loads but no "
                                 "flexible body takes it in the variant; name it in the variant's modes")
    return tuple(float(x) for x in times)
