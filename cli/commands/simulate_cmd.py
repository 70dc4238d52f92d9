"""`nomo simulate SCENE -o DIR`: compute what the scene's plan lacks, run the multibody simulation, write results."""
from __future__ import annotations

import os

from mpi4py import MPI

from core.console import Console


def register(sub) -> None:
    """Add `nomo simulate` to the sub-command parsers ``sub``."""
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
    p.add_argument("--fields", action="store_true",
                   help="also write the deformed bodies over time: DIR/fields.xdmf + fields.h5 for ParaView "
                        "(Warp By Vector 'deformation' shows it magnified)")
    p.add_argument("--fields-dt", type=float, metavar="S",
                   help="time between field frames (s; default the scene's output.dt; not finer than it)")
    p.add_argument("--fields-scale", type=float, metavar="S",
                   help="magnification of the deformation in the file and the animation (default automatic: "
                        "the largest deformation 5 %% of the scene's size)")
    p.add_argument("--animation", action="store_true",
                   help="also render DIR/animation.mp4 (ffmpeg) or .gif from the field frames (implies --fields)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(run=run)


def run(args) -> int:
    """`nomo simulate`: the scene run by scenes.run.run_scene on COMM_WORLD; the summary printed (or JSON)."""
    from core.input_checks import parse_overrides
    from scenes.library import resolve
    from scenes.run import run_scene

    comm = MPI.COMM_WORLD
    con = Console(comm, quiet=args.quiet or args.json)
    path = resolve(args.scene)
    stem = os.path.splitext(os.path.basename(path))[0]
    outdir = os.path.abspath(args.output or (stem + (f"-{args.variant}" if args.variant else "")))
    fields = None
    if args.fields or args.animation or args.fields_dt is not None or args.fields_scale is not None:
        from scenes.fields import FieldOptions

        fields = FieldOptions(dt=args.fields_dt, scale=args.fields_scale, animation=args.animation)
    run = run_scene(path, outdir, comm=comm, variant=args.variant, cache=args.cache, fields=fields,
                    overrides=parse_overrides(args.set, example="t_end=20"),
                    body_overrides=parse_overrides(args.body_set, "--body-set", "mesh.size=0.3"),
                    plots=not args.no_plots, progress=con.progress, out_name=f"-o {args.output}")
    if args.json:
        con.json(run.summary)
        return 0
    con.out(format_summary(run.summary, outdir))
    return 0


def format_summary(s: dict, outdir: str) -> str:
    """The run's summary as a few readable lines: final angles, latch times, hinge spread, counters, warnings."""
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
    for body, pk in (s.get("stress_peaks") or {}).items():
        seats = {k.rsplit(".", 1)[1]: v for k, v in s["peaks"].items()
                 if k.startswith(f"von_mises.{body}.") and not k.endswith(".max")}
        worst = max(seats, key=lambda k: abs(seats[k]["value"])) if seats else None
        lines.append(f"peak von Mises {body}: {pk['value_pa'] / 1e6:.4g} MPa at t = {pk['t']:.3f} s"
                     + (f"; at a marker: {worst} {seats[worst]['value'] / 1e6:.4g} MPa at t = "
                        f"{seats[worst]['t']:.3f} s" if worst else ""))
    c = s["counters"]
    lines.append(f"{c['steps']} steps, {c['newton_iterations']} Newton iterations, {c['rejected_steps']} rejected, "
                 f"{c['factorizations']} factorizations; max |g| {s['drift']['max_constraint']:.3g}; "
                 f"{s['ms_per_step']:.3f} ms/step; wall {s['wall_s']:.2f} s")
    for w in s["warnings"]:
        lines.append(f"warning: {w}")
    lines.append(f"results: {outdir}")
    return "\n".join(lines)
