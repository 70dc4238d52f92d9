"""Run a scene end to end: the one library entry point behind `nomo simulate`, `nomo demo` and the benchmarks.

    run_scene(path, out_dir, comm=comm)
        scene checked (--set overrides, body-file overrides, variant; every body file read once)
        ─► plan (scenes/plan.py) ─► missing modal data computed (all ranks of ``comm``)
        ─► system built and integrated, results written to out_dir (rank 0)
        ─► SceneRun: the summary on every rank, the outcome on rank 0
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

from core.errors import InputError
from core.parallel import run_on_root

__all__ = ["SceneRun", "check_results_folder", "run_scene"]


@dataclass
class SceneRun:
    """What run_scene did: the summary (every rank), the plan, the reduction wall time (s), the outcome (rank 0).

    summary:     the JSON summary (scenes.simulate.summarise) with ``variant`` and ``files`` added
    plan:        the plan the modal data came from (scenes.plan.Plan)
    reduction_s: wall time of computing the missing modal data
    outcome:     the scenes.simulate.Outcome (system, integrator result) on rank 0; None on other ranks
    """

    summary: dict
    plan: object
    reduction_s: float
    outcome: object = None


def check_results_folder(out_dir: str, name: str | None = None) -> None:
    """``out_dir`` can hold the results: its parent folder exists, it is not a file, and it is writable.

    ``name`` says how the caller gave it in the message (the command line: ``-o DIR``).
    """
    from core.files import check_output_folder

    name = name or f"results folder '{out_dir}'"
    out_dir = os.path.abspath(out_dir)
    parent = os.path.dirname(out_dir)
    if not os.path.isdir(parent):
        raise InputError(f"{name}: folder '{parent}' does not exist; create it first")
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise InputError(f"{name}: '{out_dir}' is a file; give a folder for the results")
    check_output_folder(out_dir if os.path.isdir(out_dir) else parent, name)


def _check_field_data(sc, plan, fields) -> None:
    """Before any work: each flexible body's file stores what --fields (mode shapes) and the "stresses"
    output quantity (stress modes) read; the message names the body file and the fix."""
    from scenes.effects import body_terms

    stresses = "stresses" in sc.output["quantities"]
    for bp in plan.bodies:
        if bp.kind != "flexible" or not body_terms(sc.bodies[bp.body].effects).get("flexible"):
            continue
        bf = bp.resolved
        for wanted, have, key, why in ((fields is not None, bf.mode_shapes, "mode_shapes", "--fields draws"),
                                       (stresses, bf.stress_modes, "stress_modes", "output quantity 'stresses' reads")):
            if wanted and not have:
                raise InputError(f"{sc.source}: body '{bp.body}' ({bp.body_file}): the {why} its "
                                 f"{key.replace('_', ' ')}, which the body file does not store; set "
                                 f"options.{key} = true there, or set = {{\"options.{key}\" = true}} in "
                                 f"[bodies.{bp.body}], or --body-set options.{key}=true")


def run_scene(path: str, out_dir: str, *, comm, variant: str | None = None, cache: str | None = None,
              overrides: dict | None = None, body_overrides: dict | None = None, plots: bool = True,
              progress=None, progress_every_s: float = 10.0, out_name: str | None = None,
              fields=None) -> SceneRun:
    """Check, plan, reduce what is missing, simulate and write the results of the scene file ``path``.

    Collective on ``comm``: the reductions run on every rank, the multibody run and the files on rank 0.
    ``overrides``: scene values ({dotted key: value}, bare t_end, dt, ... as scenes.simulate.SET_ALIASES);
    ``body_overrides``: body-file values for every flexible body; ``variant``: a [variants.NAME];
    ``cache``: the modal data cache (default .nomo-cache/ beside the scene). Results go to ``out_dir``:
    results.h5, outputs.csv, summary.json and (``plots``) plots/*.png, staged and renamed. ``progress``
    receives progress lines (the integrator's every ``progress_every_s`` s of wall time); ``out_name``
    names ``out_dir`` in input errors. ``fields`` (a scenes.fields.FieldOptions): also the deformed bodies
    over time, fields.xdmf + fields.h5 and the animation (scenes/fields.py). Every input is checked
    before any work.
    """
    from scenes.plan import make_plan
    from scenes.simulate import build_system, ensure_modal_data, load_scene_with, run_setup, write_results

    say = progress or (lambda msg: None)
    scene = load_scene_with(path, overrides, body_overrides)
    sc = scene.with_variant(variant)                  # checks the name before any work
    out_dir = os.path.abspath(out_dir)
    check_results_folder(out_dir, out_name)
    if fields is not None:
        from scenes.fields import check_field_options

        check_field_options(fields, sc.output["dt"])

    plan = make_plan(scene, variant, cache)           # a --cache that is a file is rejected here
    _check_field_data(sc, plan, fields)
    say(f"scene {sc.title}: {len(sc.bodies)} bodies, {len(sc.joints)} joints, {len(sc.forces)} force "
        f"elements; effects {', '.join(sc.effects) or 'none'}; {len(plan.to_compute)} modal data file(s) to compute")
    t0 = time.perf_counter()
    paths = ensure_modal_data(plan, comm, progress=progress)
    reduction_s = time.perf_counter() - t0

    held = {}

    def simulate() -> dict:
        setup = build_system(sc, paths)
        setup.system.assemble()
        n_b = sum(b.n_modes for b in setup.bodies.values())
        say(f"system: {len(setup.bodies)} bodies ({n_b} modal coordinates), {setup.system.n_w} velocities, "
            f"{setup.system.n_c} constraint equations; dt {sc.solver['dt']:g} s to t_end {sc.t_end:g} s")
        outcome = run_setup(setup, progress=progress, every_s=progress_every_s)
        outcome.summary["variant"] = variant
        if fields is not None:
            from scenes.fields import write_scene_fields

            say(f"fields: the deformed bodies every {fields.dt or sc.output['dt']:g} s"
                + (" and the animation" if fields.animation else ""))
            info = write_scene_fields(out_dir, outcome, paths, fields, title=sc.title)
            outcome.summary["fields"] = {k: v for k, v in info.items() if k != "files"}
            say(f"fields: {info['frames']} frames, deformation magnified {info['magnification']:g} times: "
                + ", ".join(os.path.basename(f) for f in info["files"]))
        files = write_results(out_dir, outcome, variant, plots=plots)
        if fields is not None:
            files += info["files"]
        outcome.summary["files"] = files
        say(f"wrote {len(files)} files to {out_dir}")
        held["outcome"] = outcome
        return outcome.summary

    summary = run_on_root(comm, simulate, what="simulation")
    return SceneRun(summary, plan, reduction_s, held.get("outcome"))
