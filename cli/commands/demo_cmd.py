"""`nomo demo`: the main job end to end on built-in defaults.

The solar-array wing deployment (scenes/library/solar_array_deployment.toml) on a coarse mesh of
the default yoke and panel (body-file override ``mesh.size = 0.3``): the plan, the reductions it
needs (cached in DIR/cache), the 500 s simulation (jump-out, motor from 250 s, latching near 360 s)
and its results in DIR: results.h5, outputs.csv, plots/*.png, summary.json.
"""
from __future__ import annotations

import argparse
import os

from mpi4py import MPI

from core.console import Console

DEMO_SCENE = "solar_array_deployment"
DEMO_MESH_SIZE = 0.3     # m: coarse (the default meshes use 0.15); the deployment needs the modes, not stresses


def register(sub) -> None:
    p = sub.add_parser("demo", help="the main job end to end on built-in defaults (the solar-array deployment)")
    p.add_argument("-o", "--output", default="demo-output", metavar="DIR", help="output folder (default demo-output)")
    p.add_argument("--t-end", type=float, default=None, metavar="S", help="simulate S seconds instead of the "
                                                                         "scene's 500 s")
    p.add_argument("--variant", metavar="NAME", help="one of the scene's model variants")
    p.set_defaults(run=run)


def run(args) -> int:
    from cli.commands import simulate_cmd
    from cli.system_info import format_info, system_info

    con = Console(MPI.COMM_WORLD)
    con.out(f"nomo demo: the {DEMO_SCENE.replace('_', ' ')} scene on a coarse mesh (mesh.size = {DEMO_MESH_SIZE} m)")
    con.out(format_info(system_info()))
    con.out()
    out = os.path.abspath(args.output)
    sim = argparse.Namespace(scene=DEMO_SCENE, output=out, variant=args.variant, cache=os.path.join(out, "cache"),
                             set=[] if args.t_end is None else [f"t_end={args.t_end!r}"],
                             body_set=[f"mesh.size={DEMO_MESH_SIZE!r}"], no_plots=False, json=False, quiet=False)
    rc = simulate_cmd.run(sim)
    con.out(f"plots: {os.path.join(out, 'plots')}; summary: {os.path.join(out, 'summary.json')}; "
            f"wall time {con.elapsed():.1f} s")
    return rc
