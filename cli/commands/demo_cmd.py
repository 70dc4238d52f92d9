"""`nomo demo`: the main job end to end on built-in defaults.

The solar-array wing deployment (scenes/library/solar_array_deployment.toml) on a coarse mesh of
the default yoke and panel (body-file override ``mesh.size = 0.3``): the plan, the reductions it
needs (cached in DIR/cache), the 500 s simulation (jump-out, motor from 250 s, latching near 360 s)
with error-controlled steps (``solver.local_error_tol = 0.1``: docs/multibody.md; ``--fixed-step``
takes the scene's fixed 10 ms step instead, the scene's own default)
and its results in DIR: results.h5, outputs.csv, plots/*.png, summary.json, the deformed bodies
every 5 s (fields.xdmf + fields.h5, for ParaView) and their animation (animation.mp4, or .gif where
matplotlib finds no ffmpeg).
"""
from __future__ import annotations

import os
import sys

from mpi4py import MPI

from core.console import Console

DEMO_SCENE = "solar_array_deployment"
DEMO_MESH_SIZE = 0.3     # m: coarse (the default meshes use 0.15); the deployment needs the modes, not stresses
DEMO_FIELDS_DT = 5.0     # s between field frames: 101 frames of the 500 s run (a 10 s movie at 10 frames/s)
# The local error tolerance of the demo's steps: on the default meshes it reproduces the latch times to
# ~0.01 s and the peaks of hinge spread and cable forces to < 1 % of the fixed-step runs
# (bench/bench_deployment.py --local-error-tol 0.1 --reference-dt 0.005 prints the comparison).
DEMO_LOCAL_ERROR_TOL = 0.1


def register(sub) -> None:
    """Add `nomo demo` to the sub-command parsers ``sub``."""
    p = sub.add_parser("demo", help="the main job end to end on built-in defaults (the solar-array deployment)")
    p.add_argument("-o", "--output", default="demo-output", metavar="DIR", help="output folder (default demo-output)")
    p.add_argument("--t-end", type=float, default=None, metavar="S", help="simulate S seconds instead of the "
                                                                         "scene's 500 s")
    p.add_argument("--variant", metavar="NAME", help="one of the scene's model variants")
    p.add_argument("--fields-dt", type=float, metavar="S", help=f"time between the field and animation frames "
                                                               f"(default {DEMO_FIELDS_DT:g} s)")
    p.add_argument("--local-error-tol", type=float, default=DEMO_LOCAL_ERROR_TOL, metavar="TOL",
                   help=f"error-controlled steps with this local error tolerance (default {DEMO_LOCAL_ERROR_TOL:g})")
    p.add_argument("--fixed-step", action="store_true", help="the scene's fixed step (10 ms) instead")
    p.set_defaults(run=run)


def _overrides(args) -> dict:
    """The scene overrides of the demo's options (t_end, the error-controlled step)."""
    out = {} if args.t_end is None else {"t_end": args.t_end}
    if not args.fixed_step:
        out["solver.local_error_tol"] = args.local_error_tol
    return out


def run(args) -> int:
    """`nomo demo`: the system header, then the library scene run by scenes.run.run_scene on COMM_WORLD."""
    from cli.commands.simulate_cmd import format_summary
    from cli.system_info import format_info, system_info
    from scenes.library import path_for
    from scenes.run import run_scene

    comm = MPI.COMM_WORLD
    con = Console(comm)
    con.out(f"nomo demo: the {DEMO_SCENE.replace('_', ' ')} scene on a coarse mesh (mesh.size = {DEMO_MESH_SIZE} m)")
    con.out(format_info(system_info()))
    con.out()
    out = os.path.abspath(args.output)
    from scenes.fields import FieldOptions

    fields = FieldOptions(dt=DEMO_FIELDS_DT if args.fields_dt is None else args.fields_dt, animation=True)
    if comm.rank == 0 and os.path.isdir(os.path.dirname(out)):
        # the demo's cache lives in its output folder, and a cache folder's parent must exist
        # (scenes.simulate.ensure_modal_data): make the output folder first; a missing parent is
        # left to run_scene's check, which names it
        os.makedirs(out, exist_ok=True)
    comm.barrier()
    run = run_scene(path_for(DEMO_SCENE), out, comm=comm, variant=args.variant, cache=os.path.join(out, "cache"),
                    fields=fields,
                    overrides=_overrides(args),
                    body_overrides={"mesh.size": DEMO_MESH_SIZE}, progress=con.progress, out_name=f"-o {out}")
    con.out(format_summary(run.summary, out))
    dfx = sys.modules.get("reference.dolfinx_compat")    # loaded only where a reduction ran
    jit_s, jit_n = dfx.jit_time() if dfx is not None else (0.0, 0)
    con.out(f"phases: modal data {run.reduction_s:.1f} s ({len(run.plan.to_compute)} reduction(s); form "
            f"compilation, JIT, {jit_s:.1f} s for {jit_n} forms), simulation {run.summary['wall_s']:.1f} s")
    con.out(f"plots: {os.path.join(out, 'plots')}; summary: {os.path.join(out, 'summary.json')}; "
            f"wall time {con.elapsed():.1f} s")
    return 0
