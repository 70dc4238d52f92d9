"""`nomo simulate SCENE -o DIR`: compute what the scene's plan lacks, run the multibody simulation, write results."""
from __future__ import annotations

import os

from mpi4py import MPI

from core.console import Console
from core.errors import InputError
from core.parallel import run_on_root


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run a scene: missing modal data computed (cached), then the simulation",
                       description="Checks the scene, computes the modal data its plan lacks (cached by content "
                                   "hash, see `nomo plan`), builds the multibody system with only the effects the "
                                   "scene lists and integrates it. Writes DIR/results.h5 (time histories), "
                                   "DIR/outputs.csv, DIR/plots/*.png and DIR/summary.json (docs/scenes.md). "
                                   "SCENE is a file or a library scene name (e.g. solar_array_deployment).")
    p.add_argument("scene", metavar="SCENE.toml")
    p.add_argument("-o", "--output", metavar="DIR", help="results folder (default: ./<scene>[-<variant>])")
    p.add_argument("--variant", metavar="NAME", help="apply a [variants.NAME] of the scene (mode sets per body)")
    p.add_argument("--cache", metavar="DIR", help="cache folder (default: .nomo-cache/ beside the scene)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene value, e.g. --set t_end=20, --set solver.dt=0.005 (repeatable)")
    p.add_argument("--body-set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a body-file value of every flexible body, e.g. --body-set mesh.size=0.3 "
                        "(a coarse mesh; repeatable)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(run=run)


def run(args) -> int:
    from core.input_checks import parse_overrides
    from scenes.library import resolve
    from scenes.plan import make_plan
    from scenes.simulate import ensure_modal_data, load_scene_with

    comm = MPI.COMM_WORLD
    con = Console(comm, quiet=args.quiet or args.json)
    path = resolve(args.scene)
    scene = load_scene_with(path, parse_overrides(args.set, "scene.t_end=2.0"),
                            parse_overrides(args.body_set, "mesh.size=0.3"))
    if args.variant is not None:
        scene.with_variant(args.variant)            # checks the name before any work
    sc = scene.with_variant(args.variant)
    stem = os.path.splitext(os.path.basename(path))[0]
    outdir = os.path.abspath(args.output or (stem + (f"-{args.variant}" if args.variant else "")))
    parent = os.path.dirname(outdir)
    if not os.path.isdir(parent):
        raise InputError(f"-o {args.output}: folder '{parent}' does not exist; create it first")
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise InputError(f"-o {args.output}: '{outdir}' is a file; give a folder for the results")

    plan = make_plan(scene, args.variant, args.cache)
    todo = sorted({b.modal_data.hash for b in plan.bodies if b.modal_data is not None and not b.modal_data.cached})
    con.progress(f"scene {sc.title}: {len(sc.bodies)} bodies, {len(sc.joints)} joints, {len(sc.forces)} force "
                 f"elements; effects {', '.join(sc.effects) or 'none'}; {len(todo)} modal data file(s) to compute")
    paths = ensure_modal_data(plan, sc, comm, progress=con.progress)

    summary = run_on_root(comm, lambda: _simulate(sc, paths, outdir, args, con), what="simulation")
    if args.json:
        con.json(summary)
        return 0
    con.out(format_summary(summary, outdir))
    return 0


def _simulate(sc, paths, outdir, args, con) -> dict:
    from scenes.simulate import build_system, run_setup, write_results

    setup = build_system(sc, paths)
    setup.system.assemble()
    n_b = sum(b.n_modes for b in setup.bodies.values())
    con.progress(f"system: {len(setup.bodies)} bodies ({n_b} modal coordinates), {setup.system.n_w} velocities, "
                 f"{setup.system.n_c} constraint equations; dt {sc.solver['dt']:g} s to t_end {sc.t_end:g} s")
    outcome = run_setup(setup, progress=con.progress)
    outcome.summary["variant"] = args.variant
    files = write_results(outdir, outcome, args.variant, plots=not args.no_plots)
    outcome.summary["files"] = files
    con.progress(f"wrote {len(files)} files to {outdir}")
    return outcome.summary


def format_summary(s: dict, outdir: str) -> str:
    lines = [f"{s['title']}" + (f" ({s['variant']})" if s.get("variant") else "") + f": t = {s['t_end']:g} s"]
    if s["final_joint_angles_deg"]:
        lines.append("final hinge angles [deg]: " + ", ".join(f"{k} {v:.3f}" for k, v in
                                                               s["final_joint_angles_deg"].items()))
    if s["latch_times_s"]:
        lines.append("latch times [s]: " + ", ".join(f"{k} {'-' if v is None else f'{v:.3f}'}"
                                                     for k, v in s["latch_times_s"].items()))
    sp = s.get("hinge_spread")
    if sp:
        lines.append(f"hinge spread: max {sp['max_deg']:.3f} deg at t = {sp['t']:.3f} s, final {sp['final_deg']:.4f} "
                     f"deg ({', '.join(sp['hinges'])})")
    c = s["counters"]
    lines.append(f"{c['steps']} steps, {c['newton_iterations']} Newton iterations, {c['rejected_steps']} rejected, "
                 f"{c['factorizations']} factorizations; max |g| {s['drift']['max_constraint']:.3g}; "
                 f"{s['ms_per_step']:.3f} ms/step; wall {s['wall_s']:.2f} s")
    for w in s["warnings"]:
        lines.append(f"warning: {w}")
    lines.append(f"results: {outdir}")
    return "\n".join(lines)
