"""Run a study: the reference, then each variant once, each result kept as it completes.

    run_study(study, out_dir, comm=comm)
        reference: each case's own nodal analysis                       -> out_dir/variants/reference.json
        nodal variant: each case re-run with the variant's analysis     -> out_dir/variants/<name>.json
        modal variant: the body reduced once (cached by content hash in out_dir/cache/), then each case
                       solved on the reduced body (multibody.statics)   -> out_dir/variants/<name>.json
                       or, with ``scenes``, each case run as a quasi-static scene (its end state, shown settled)
        the table, the Pareto plot and summary.json (scenes.study.report)

Each variant's result is written atomically as it completes, with the content hash of its inputs
(the case, body and study text it used, its overrides, nomo's schema versions): a rerun with the
same inputs takes it from the file instead of computing it (after a killed run, only the variants
that did not finish run again). A variant that fails is recorded with its error and the others
still run. Costs are split into what is paid once (meshing and assembly for a nodal variant, the
reduction for a modal one) and what is paid per run (each case's solve).
"""
from __future__ import annotations

import json
import os
import re
import time
import traceback

import numpy as np

from core.errors import InputError, NomoError, NumericalError
from core.files import atomic_file
from core.parallel import run_on_root
from scenes.plan import cache_entry_state, content_hash, file_text, modal_data_key
from scenes.study.memory import PeakMemory

__all__ = ["RESULT_SCHEMA", "run_study", "settle_residual", "slug", "variant_path"]

RESULT_SCHEMA = "nomo-study-variant/1"


def slug(name: str) -> str:
    """A variant's name as a file name (runs of other characters become one underscore)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "variant"


def variant_path(out_dir: str, name: str) -> str:
    """The result file of variant ``name`` (the reference is ``reference``) under ``out_dir``."""
    return os.path.join(out_dir, "variants", f"{slug(name)}.json")


def _hash(obj) -> str:
    """Content hash of a variant's inputs (scenes.plan.content_hash), with the result and modal schemas."""
    from reduction.modal_data import SCHEMA as MODAL_SCHEMA

    return content_hash({"result_schema": RESULT_SCHEMA, "modal_schema": MODAL_SCHEMA, **obj})


def _cached(path: str, inputs_hash: str):
    """The stored result at ``path`` if it completed with these inputs, else None."""
    try:
        with open(path, encoding="utf-8") as f:
            stored = json.load(f)
    except (OSError, ValueError):
        return None
    if stored.get("schema") == RESULT_SCHEMA and stored.get("inputs_hash") == inputs_hash and stored.get("status") == "ok":
        return stored
    return None


def _write(comm, path: str, result: dict) -> None:
    def work():
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with atomic_file(path) as tmp:
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(result, f, indent=2)
    run_on_root(comm, work, what=f"writing {path}")


def _motions(result_motions: dict, points) -> dict:
    return {p: [float(v) for v in result_motions[p]] for p in points}


# ------------------------------------------------------------------------------- nodal
def _window(study) -> dict:
    """The case overrides that cut a transient study's runs to its time window ([outputs] t_end)."""
    return {"analysis.t_end": study.t_end} if study.t_end is not None else {}


def _run_nodal(study, case_path: str, overrides: dict, comm, say, static: bool = False, runs: str | None = None) -> dict:
    """One case's nodal analysis: interface motions at the study's points, times, DOFs, iterations.

    A transient analysis also gives the points' histories (``times`` s, ``histories`` {point: (n, 6)});
    ``static``: the case's linear static solution on the same model too (``static`` motions: the
    a-priori completeness of a transient study's modal variants is measured against it). ``runs``:
    the folder for what the analysis writes beside its result (a transient's field snapshots,
    <runs>/<case>_fields.xdmf), so that a study writes nothing outside its results folder.
    """
    from reference.analyses import runner
    from reference.case import load_case
    from reference.model import build_model

    case = load_case(case_path, {**overrides, **_window(study)})
    t0 = time.perf_counter()
    model = build_model(case, comm)
    if runs is not None:
        run_on_root(comm, lambda: os.makedirs(runs, exist_ok=True), what=f"creating {runs}")
        model.output_path = os.path.join(runs, os.path.basename(case_path))
    model.K, model.M                         # assembled here (then cached): part of what is paid once
    t1 = time.perf_counter()
    say(f"  {os.path.basename(case_path)}: {case.analysis} on {model.n_dofs} DOFs")
    result = runner(case.analysis)(model, progress=lambda msg: say(f"    {msg}"))
    t2 = time.perf_counter()
    final = result.final_interfaces()
    motions = {p: final[p]["u"] + final[p]["rot"] for p in study.points}
    out = {"motions": _motions(motions, study.points), "once_s": t1 - t0, "run_s": t2 - t1,
           "n_dofs": int(model.n_dofs)}
    if result.step_kind == "time":
        out["times"] = [float(t) for t in result.steps]
        out["histories"] = {p: np.asarray(result.histories[p], float).tolist() for p in study.points}
    for key in ("newton_iterations", "load_factor"):
        if key in result.summary:
            value = result.summary[key]
            out[key] = int(np.sum(value)) if key == "newton_iterations" else float(value)
    if static:
        lin = runner("linear_static")(model, progress=lambda msg: say(f"    {msg}")).final_interfaces()
        out["static"] = _motions({p: lin[p]["u"] + lin[p]["rot"] for p in study.points}, study.points)
    return out


def _nodal_variant(study, name: str, overrides: dict, comm, say, static: bool = False, out_dir: str = ".") -> dict:
    cases = {}
    runs = os.path.join(out_dir, "runs", slug(name))
    for path in study.cases:
        cases[os.path.basename(path)] = _run_nodal(study, path, overrides, comm, say, static, runs)
    cost = {"once_s": sum(c["once_s"] for c in cases.values()), "per_run_s": sum(c["run_s"] for c in cases.values()),
            "n_dofs": max(c["n_dofs"] for c in cases.values())}
    if any("newton_iterations" in c for c in cases.values()):
        cost["newton_iterations"] = sum(c.get("newton_iterations", 0) for c in cases.values())
    keep = ("motions", "run_s", "times", "histories", "static")
    return {"cases": {k: {key: c[key] for key in keep if key in c} for k, c in cases.items()}, "cost": cost}


# ------------------------------------------------------------------------------- modal
def _modal_variant(study, variant, out_dir: str, comm, say) -> dict:
    """Reduce the body once (cached by content hash), then solve every case on the reduced body."""
    from multibody.statics import modal_static
    from reduction.body_file import load_body_file
    from reduction.modal_data import read_modal_data, write_modal_data
    from reduction.reduce_body import reduce_body
    from reference.case import load_case

    bf = load_body_file(variant.body, variant.overrides)
    # Keyed as the scene plan keys its modal data: the same body and overrides give the same file name.
    key = modal_data_key(bf, variant.overrides)[1]
    path = os.path.join(out_dir, "cache", f"{key}.h5")
    t0 = time.perf_counter()
    state, why = cache_entry_state(path, key)      # the entry must carry its content hash (scenes/plan.py)
    reduced_now = state != "hit"
    if reduced_now:
        if state == "bad":
            say(f"  warning: cache entry {path} {why}: recomputing it")
        say(f"  reducing {os.path.basename(variant.body)} ({len(variant.overrides)} override(s)) -> {path}")
        red = reduce_body(bf, comm, progress=lambda msg: say(f"    {msg}"))
        def write(data=red.data):
            os.makedirs(os.path.dirname(path), exist_ok=True)
            write_modal_data(path, data, cache_key=key)
        run_on_root(comm, write, what=f"writing {path}")
    once = time.perf_counter() - t0

    def solve_all():
        data = read_modal_data(path)
        out = {}
        for case_path in study.cases:
            case = load_case(case_path)
            t = time.perf_counter()
            s = modal_static(data, case.supports, case.loads, source=case_path)
            out[os.path.basename(case_path)] = {"motions": _motions(s.motions, study.points),
                                                "run_s": time.perf_counter() - t, "cond": s.cond}
        return out, _a_priori(data)

    cases, apriori = run_on_root(comm, solve_all, what=f"the modal static solves of {variant.name}")
    cost = {"once_s": once, "per_run_s": sum(c["run_s"] for c in cases.values()), "n_modes": apriori["n_modes"],
            "reduced_in_this_run": reduced_now, "modal_data": path}
    return {"cases": cases, "cost": cost, "a_priori": apriori}


def _a_priori(data) -> dict:
    """What the modal data says of its mode set before any run: modes by kind, the largest frequency kept."""
    freqs = data.frequencies_hz
    return {"n_modes": int(data.n_modes), "f_max_hz": float(np.max(freqs)) if len(freqs) else None,
            "kinds": {k: int(sum(1 for x in data.kinds if x == k)) for k in sorted(set(data.kinds))}}


def _simulate_points(study, scene_path: str, over: dict, body_over: dict, run_dir: str, out_dir: str, comm, say):
    """Simulate ``scene_path`` with ``over`` (scene) and ``body_over`` (its flexible body), the study's points as
    markers of its one flexible body in six components; into ``run_dir``, the modal data cached in out_dir/cache/.

    Collective. Returns (run, times, histories {point: (n, 6)}, the modal data artefact, whether it was reduced
    in this run): the times and histories on every rank.
    """
    from scenes.plan import make_plan
    from scenes.run import run_scene
    from scenes.simulate import load_scene_with

    scene = load_scene_with(scene_path, over, body_over)
    body = next(b.name for b in scene.bodies.values() if b.kind == "flexible")
    over = {**over, "output.markers": [{"marker": f"{body}.{p}", "quantities": ["x", "y", "z", "rx", "ry", "rz"]}
                                       for p in study.points]}
    cache = os.path.join(out_dir, "cache")
    plan = make_plan(load_scene_with(scene_path, over, body_over), None, cache)
    art = next(b.modal_data for b in plan.bodies if b.kind == "flexible")
    reduced_now = not art.cached
    run_on_root(comm, lambda: os.makedirs(os.path.dirname(run_dir), exist_ok=True), what=f"creating {run_dir}")
    run = run_scene(scene_path, run_dir, comm=comm, cache=cache, overrides=over, body_overrides=body_over,
                    plots=False, progress=lambda msg: say(f"    {msg}"))
    held = run.outcome

    def collect():
        res = held.result
        hist = {p: np.column_stack([np.asarray(res.outputs[f"{body}.{p}.{q}"], float)
                                    for q in ("x", "y", "z", "rx", "ry", "rz")]) for p in study.points}
        return [float(t) for t in res.t], hist

    times, hist = run_on_root(comm, collect, what=f"the histories of {scene_path}")
    return run, times, hist, art, reduced_now


def _scene_variant(study, variant, out_dir: str, comm, say) -> dict:
    """A transient study's modal variant: its scene simulated over the study's window (`nomo simulate`).

    The scene's flexible body takes the variant's [modes] and body-file overrides, the scene its
    ``effects`` and step; the outputs are the points' markers in six components at every step, over
    the reference case's time window and (unless the variant gives ``dt``) its step. The modal data
    is cached in out_dir/cache/ by the plan's content hash, as `nomo simulate --cache` does; the
    scene's files go to out_dir/runs/<variant>/.
    """
    from multibody.statics import modal_static
    from reduction.modal_data import read_modal_data
    from reference.case import load_case

    case = load_case(study.cases[0], {**study.reference_overrides, **_window(study)})
    dt, t_end = float(case.options["dt"]), float(case.options["t_end"])
    over = {"scene.t_end": t_end, "solver.dt": dt, "output.dt": dt, **variant.scene_overrides}
    run, times, hist, art, reduced_now = _simulate_points(study, variant.scene, over, variant.overrides,
                                                          os.path.join(out_dir, "runs", slug(variant.name)),
                                                          out_dir, comm, say)

    def static():
        data = read_modal_data(art.path)
        st = modal_static(data, case.supports, case.loads, source=study.cases[0])
        return _motions(st.motions, study.points), _a_priori(data)

    st, apriori = run_on_root(comm, static, what=f"the static completeness of {variant.name}")
    c = run.summary.get("counters", {})
    name = os.path.basename(study.cases[0])
    cost = {"once_s": run.reduction_s, "per_run_s": float(run.summary["wall_s"]), "n_modes": apriori["n_modes"],
            "reduced_in_this_run": reduced_now, "modal_data": art.path, "steps": int(c.get("steps", 0)),
            "newton_iterations": int(c.get("newton_iterations", 0))}
    case_out = {"times": times, "histories": {p: h.tolist() for p, h in hist.items()}, "static": st,
                "motions": {p: h[-1].tolist() for p, h in hist.items()}, "run_s": cost["per_run_s"]}
    return {"cases": {name: case_out}, "cost": cost, "a_priori": apriori,
            "scene_results": run.summary.get("files", [])}


def settle_residual(times, histories: dict, window: float) -> float:
    """How far a quasi-static run still moved at its end: over the last ``window`` s, the largest of
    max_t ‖u(t) − u(t_end)‖ / ‖u(t_end)‖ (translations) and the same for the rotations, over the points.

    A run whose residual is below the study's tolerance has reached its static end state to that
    fraction (the end state's own motion is the measure's unit, as for the vector errors).
    """
    t = np.asarray(times, float)
    inside = t >= t[-1] - window * (1.0 + 1e-9)
    worst = 0.0
    for h in histories.values():
        h = np.asarray(h, float)
        end = h[-1]
        for sl in (slice(0, 3), slice(3, 6)):
            size = float(np.linalg.norm(end[sl]))
            if size > 0.0:
                worst = max(worst, float(np.max(np.linalg.norm(h[inside, sl] - end[sl], axis=1))) / size)
    return worst


def _quasi_static_variant(study, variant, out_dir: str, comm, say) -> dict:
    """A static study's modal variant run as quasi-static scenes: one scene per case, simulated as written
    (its load ramp, hold and damping), the end state compared; the variant fails if a run has not settled.

    The scene's flexible body takes the variant's [modes] and body-file overrides, the scene its
    ``effects``; each run goes to out_dir/runs/<variant>/<case>/. ``settle`` per case: the residual
    motion over the study's settle window (settle_residual), which must be below its tolerance.
    """
    from reduction.modal_data import read_modal_data

    cases, once, per_run, steps, newton, reduced, art = {}, 0.0, 0.0, 0, 0, False, None
    window, tol = study.settle["window"], study.settle["tolerance"]
    for case_path, scene_path in zip(study.cases, variant.scenes):
        name = os.path.basename(case_path)
        say(f"  {name}: quasi-static run of {os.path.basename(scene_path)}")
        run_dir = os.path.join(out_dir, "runs", slug(variant.name), slug(os.path.splitext(name)[0]))
        run, times, hist, art, now = _simulate_points(study, scene_path, dict(variant.scene_overrides),
                                                      variant.overrides, run_dir, out_dir, comm, say)
        residual = settle_residual(times, hist, window)
        if not residual < tol:
            raise NumericalError(f"{variant.name}: the quasi-static run of {scene_path} for {name} has not settled: "
                                 f"over its last {window:g} s the points still moved by {residual:.2e} of their end "
                                 f"motion (outputs.settle.tolerance = {tol:g}); hold the load longer (a later "
                                 "[scene] t_end) or damp the scene more")
        c = run.summary.get("counters", {})
        wall = float(run.summary["wall_s"])
        cases[name] = {"motions": {p: h[-1].tolist() for p, h in hist.items()}, "run_s": wall, "settle": residual,
                       "t_end": float(times[-1])}
        once += run.reduction_s
        per_run += wall
        steps += int(c.get("steps", 0))
        newton += int(c.get("newton_iterations", 0))
        reduced = reduced or now
    apriori = run_on_root(comm, lambda: _a_priori(read_modal_data(art.path)), what=f"the modes of {variant.name}")
    cost = {"once_s": once, "per_run_s": per_run, "n_modes": apriori["n_modes"], "reduced_in_this_run": reduced,
            "modal_data": art.path, "steps": steps, "newton_iterations": newton}
    return {"cases": cases, "cost": cost, "a_priori": apriori,
            "settle": {"window": window, "tolerance": tol, "largest": max(c["settle"] for c in cases.values())}}


# ------------------------------------------------------------------------------- scene studies
def _scene_inputs(study, v) -> dict:
    """What a scene study's run reads: the scene's text, its body files' texts, the run's variant and overrides."""
    from scenes.simulate import load_scene_with

    sc = load_scene_with(study.scene, v.scene_overrides)
    bodies = sorted({b.body_file for b in sc.bodies.values() if b.kind == "flexible"})
    out = {"kind": "scene", "scene": file_text(study.scene), "bodies": [file_text(b) for b in bodies],
           "variant": v.scene_variant, "overrides": v.scene_overrides,
           "outputs": {k: list(x) if isinstance(x, tuple) else x for k, x in study.scene_outputs.items()}}
    if _measures_loads(study, v):
        out["loads_at"] = list(study.loads_at)
    return out


def _measures_loads(study, v) -> bool:
    """A level of the reference of a study whose variants select modes from its measured interface loads."""
    return bool(study.loads_at) and any(v is lv for lv in study.levels)


def _scene_study_run(study, v, out_dir: str, comm, say) -> dict:
    """One run of a scene study (a level of the reference, or a variant): the scene simulated, its outputs kept.

    Kept (as the one "case" named "scene"): the markers' histories in six components, the latch
    times, the peak cable tensions and the hinge spread over time (deg), as the study's [outputs] ask.
    """
    from reduction.modal_data import read_modal_data
    from scenes.plan import make_plan
    from scenes.run import run_scene
    from scenes.simulate import hinge_spread_history, load_scene_with

    outs = study.scene_outputs
    scene = load_scene_with(study.scene, v.scene_overrides)
    q = set(scene.output["quantities"])
    if outs["hinge_spread"] or outs["latch_times"]:
        q |= {"hinge_angles", "latch_times"}
    if outs["cable_forces"]:
        q.add("cable_forces")
    if _measures_loads(study, v):
        q.add("interface_loads")
    over = {**v.scene_overrides, "output.quantities": sorted(q),
            "output.markers": [{"marker": m, "quantities": list(outs["quantities"])} for m in outs["markers"]]}
    cache = os.path.join(out_dir, "cache")
    plan = make_plan(load_scene_with(study.scene, over), v.scene_variant, cache)
    reduced_now = any(not b.modal_data.cached for b in plan.bodies if b.kind == "flexible")
    runs = os.path.join(out_dir, "runs")
    run_on_root(comm, lambda: os.makedirs(runs, exist_ok=True), what=f"creating {runs}")
    run = run_scene(study.scene, os.path.join(runs, slug(v.name)), comm=comm, variant=v.scene_variant, cache=cache,
                    overrides=over, plots=False, progress=lambda msg: say(f"    {msg}"))
    held = run.outcome

    def collect():
        res = held.result
        out = {"times": [float(t) for t in res.t],
               "histories": {m: np.column_stack([np.asarray(res.outputs[f"{m}.{c}"], float)
                                                 for c in outs["quantities"]]).tolist()
                             for m in outs["markers"]}}
        if outs["latch_times"]:
            out["latch_times"] = {j: (None if t is None else float(t))
                                  for j, t in run.summary.get("latch_times_s", {}).items()}
        if outs["cable_forces"]:
            out["cable_peaks"] = {n: abs(float(p["value"])) for n, p in run.summary.get("peaks", {}).items()
                                  if n.startswith("cable.")}
        if outs["hinge_spread"]:
            spread = hinge_spread_history(held.setup, res)
            out["hinge_spread"] = None if spread is None else [float(x) for x in spread]
        if _measures_loads(study, v):            # for the variants' participation selections
            from scenes.study.measured_loads import recorded_loads

            flex = {n: b.interfaces for n, b in scene.bodies.items() if b.kind == "flexible"}
            out["interface_loads"] = recorded_loads(res.t, res.outputs, flex, study.loads_at)
        files = {}                              # the modal coordinates of the flexible bodies, all together
        for b in plan.bodies:
            if b.kind == "flexible" and b.modal_data.path not in files:
                files[b.modal_data.path] = int(read_modal_data(b.modal_data.path).n_modes)
        return out, sum(files[b.modal_data.path] for b in plan.bodies if b.kind == "flexible")

    case, n_modes = run_on_root(comm, collect, what=f"the outputs of {v.name}")
    c = run.summary.get("counters", {})
    cost = {"once_s": run.reduction_s, "per_run_s": float(run.summary["wall_s"]), "reduced_in_this_run": reduced_now,
            "steps": int(c.get("steps", 0)), "newton_iterations": int(c.get("newton_iterations", 0)),
            "dt": float(run.summary["solver"]["dt"])}
    if n_modes:
        cost["n_modes"] = n_modes
    return {"cases": {"scene": {**case, "run_s": cost["per_run_s"]}}, "cost": cost}


def _converged_reference(study, out_dir, comm, say, collect) -> dict:
    """The reference of a scene study: its levels run coarse to fine until one changes the outputs by less
    than the tolerance from the one before (scenes.study.report.scene_errors); that level is the reference.

    Each level is kept like a variant (variants/reference_level_<k>.json). The reference's result
    carries ``convergence``: each level's change from the one before, whether the rule was met and at
    which level. Every level must succeed.
    """
    from scenes.study.report import scene_errors

    levels, steps = [], []
    for k, lv in enumerate(study.levels):
        res = _run_entries(study, [(lv.name, lv)], 0, out_dir, comm, {}, say, collect)[lv.name]
        if res["status"] != "ok":
            raise NomoError(f"{study.source}: {lv.name} of the reference failed: {res.get('error')}")
        change = None if not levels else scene_errors(study, res, levels[-1])["error"]
        steps.append({"level": k + 1, "variant": lv.scene_variant, "dt": res["cost"].get("dt"), "change": change,
                      "per_run_s": res["cost"].get("per_run_s")})
        levels.append(res)
        if change is not None:
            say(f"  {lv.name}: outputs changed by {change:.3g} from level {k} (tolerance {study.tolerance:g})")
            if change < study.tolerance:
                break
    met = steps[-1]["change"] is not None and steps[-1]["change"] < study.tolerance
    if not met:
        say(f"  the reference did not converge: the last level changed the outputs by {steps[-1]['change']:.3g} "
            f"(tolerance {study.tolerance:g}); its results are the reference, marked unconverged")
    return {**levels[-1], "name": "reference", "convergence": {"levels": steps, "tolerance": study.tolerance,
                                                                "converged": met, "reference_level": len(steps)}}


# ------------------------------------------------------------------------------- the study
def run_study(study, out_dir: str, *, comm, parallel_variants: bool = False, collect: bool = False,
              progress=None) -> dict:
    """Run ``study`` (a scenes.study.schema.Study) into ``out_dir`` on ``comm``; the summary (every rank).

    Collective. The reference runs on all ranks of ``comm``. With ``parallel_variants`` the ranks
    split into min(ranks, variants) groups and variant i runs on group i mod groups (a nodal
    variant distributed over its group's ranks, a scene variant's reductions on its group and its
    simulation on the group's rank 0); the results meet on every rank before the reports. Every
    rank starts PETSc and SLEPc before the split (reference.algebra.groups: their start and exit
    are collective on COMM_WORLD, whichever group uses them). The reference must succeed (a study without it has nothing to compare); a variant
    that fails is recorded with its error and the rest still run. ``collect``: compute nothing, take
    every result from its file (a batch job's last step); a variant without one is reported missing.
    """
    from scenes.study.report import summarise, write_reports

    say = progress or (lambda msg: None)
    case_texts = {os.path.basename(p): file_text(p) for p in study.cases}
    t_start = time.perf_counter()
    entries = [("reference", None)] + [(v.name, v) for v in study.variants]
    if study.kind == "scene":
        results = {"reference": _converged_reference(study, out_dir, comm, say, collect)}
        from scenes.study.measured_loads import resolve

        study = resolve(study, results["reference"], say)     # select.loads = "measured": the reference's loads
        entries = entries[:1] + [(v.name, v) for v in study.variants]
    else:
        results = _run_entries(study, entries[:1], 0, out_dir, comm, case_texts, say, collect)
    groups = min(comm.size, len(study.variants)) if parallel_variants and not collect else 1
    if groups > 1:
        from reference.algebra.groups import free_group, start_libraries

        start_libraries(comm)        # PETSc's and SLEPc's start and exit are collective on all ranks: take them all
        color = comm.rank % groups
        sub = comm.Split(color, comm.rank)
        mine = [(i, e) for i, e in enumerate(entries[1:], start=1) if (i - 1) % groups == color]
        # Progress goes through the caller's console, which prints on rank 0 of ``comm`` only: group 0's lines.
        tagged = (lambda msg, c=color: say(f"(group {c}) {msg}"))
        done = {}
        for i, e in mine:
            done.update(_run_entries(study, [e], i, out_dir, sub, case_texts, tagged))
        free_group(sub)
        for part in comm.allgather(done if comm.rank < groups else {}):
            results.update(part)
        results = {name: results[name] for name, _ in entries}      # file order
    else:
        results.update(_run_entries(study, entries[1:], 1, out_dir, comm, case_texts, say, collect))
    summary = summarise(study, results, wall_s=time.perf_counter() - t_start, ranks=comm.size)
    summary["parallel_variants"] = groups
    run_on_root(comm, lambda: write_reports(summary, out_dir, results), what=f"writing the reports into {out_dir}")
    return summary


def _run_entries(study, entries, first: int, out_dir: str, comm, case_texts: dict, say, collect=False) -> dict:
    """Run (name, variant) entries (variant None: the reference) on ``comm``; {name: result} on every rank."""
    from mpi4py import MPI

    results = {}
    n_total = len(study.variants)
    for i, (name, v) in enumerate(entries, start=first):
        path = variant_path(out_dir, name)
        common = {"cases": case_texts, "points": list(study.points)}
        if study.kind == "transient":         # the window, and the reference's overrides (its step, its model)
            common.update({"t_end": study.t_end, "reference_overrides": study.reference_overrides})
        if v is not None and v.kind == "scene":
            inputs = _scene_inputs(study, v)
        elif v is None:
            inputs = {"kind": "reference", **common}
        elif v.kind == "nodal":
            inputs = {"kind": "nodal", **common, "overrides": v.overrides}
        else:
            inputs = {"kind": "modal", **common, "overrides": v.overrides, "body": file_text(v.body)}
            if v.scene is not None:
                inputs.update({"scene": file_text(v.scene), "scene_overrides": v.scene_overrides})
            if v.scenes:                      # quasi-static runs: their scenes, and the settling they must show
                inputs.update({"scenes": [file_text(x) for x in v.scenes], "scene_overrides": v.scene_overrides,
                               "settle": study.settle})
        h = _hash(inputs)
        stored = _cached(path, h)
        if stored is not None:
            say(f"[{i}/{n_total}] {name}: done in an earlier run ({path})")
            results[name] = {**stored, "from_earlier_run": True}
            continue
        if collect:
            fix = (f"nomo study {study.source} -o {out_dir}" + ("" if v is None else f" --only '{name}'"))
            if v is None:
                raise InputError(f"--collect: {out_dir} holds no finished reference for these inputs ({path}); "
                                 f"run it first: {fix} --reference-only")
            say(f"[{i}/{n_total}] {name}: missing")
            results[name] = {"schema": RESULT_SCHEMA, "name": name, "kind": v.kind, "status": "missing",
                             "error": f"no finished result with these inputs in {path}; run: {fix}"}
            continue
        say(f"[{i}/{n_total}] {name}" + ("" if v is None else f" ({v.kind})"))
        t0 = time.perf_counter()
        result = {"schema": RESULT_SCHEMA, "name": name, "kind": "reference" if v is None else v.kind,
                  "inputs_hash": h}
        memory = PeakMemory()
        memory.start()
        try:
            if v is None:
                result.update(_nodal_variant(study, name, study.reference_overrides, comm, say,
                                             static=study.kind == "transient", out_dir=out_dir))
            elif v.kind == "nodal":
                result.update(_nodal_variant(study, name, v.overrides, comm, say, out_dir=out_dir))
            elif v.kind == "scene":
                result.update(_scene_study_run(study, v, out_dir, comm, say))
            elif v.scene is not None:
                result.update(_scene_variant(study, v, out_dir, comm, say))
            elif v.scenes:
                result.update(_quasi_static_variant(study, v, out_dir, comm, say))
            else:
                result.update(_modal_variant(study, v, out_dir, comm, say))
            result["status"] = "ok"
        except NomoError as exc:
            if v is None:
                raise
            result.update({"status": "failed", "error": f"{type(exc).__name__}: {exc}"})
        except Exception as exc:  # noqa: BLE001 - one variant's crash must not lose the others
            if v is None:
                raise
            result.update({"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                           "traceback": traceback.format_exc(limit=6)})
        result["wall_s"] = time.perf_counter() - t0
        peak, source = memory.stop()
        peak = comm.allreduce(peak, op=MPI.MAX)          # the largest over the ranks that ran it
        if result["status"] == "ok":
            result["cost"].update({"peak_mib": peak, "peak_memory": source})
        if result["status"] != "ok":
            say(f"    failed: {result['error']}")
        _write(comm, path, result)
        results[name] = result
    return results
