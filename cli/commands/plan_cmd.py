"""`nomo plan SCENE.toml`: what a scene's effects need computed (meshes, modal data) and what is cached."""
from __future__ import annotations

from mpi4py import MPI

from core.console import Console


def register(sub) -> None:
    """Add `nomo plan` to the sub-command parsers ``sub``."""
    p = sub.add_parser("plan", help="what a scene needs computed (meshes, modal data) and what is cached",
                       description="Checks a scene file, turns its effects into the artifacts each body needs "
                                   "(mesh, modal data with or without unit geometric stiffness matrices and "
                                   "second-order terms), keys each by a content hash of its inputs and says "
                                   "whether it is in the cache or how to compute it (docs/scenes.md). "
                                   "SCENE is a file or a library scene name (e.g. solar_array_deployment).")
    p.add_argument("scene", metavar="SCENE.toml")
    p.add_argument("--variant", metavar="NAME", help="apply a [variants.NAME] of the scene (mode sets per body)")
    p.add_argument("--cache", metavar="DIR", help="cache folder (default: .nomo-cache/ beside the scene)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON on stdout")
    p.set_defaults(run=run)


def run(args) -> int:
    """`nomo plan`: the scene's plan as a table (or JSON); nothing is computed."""
    from scenes.library import resolve
    from scenes.plan import format_plan, make_plan
    from scenes.scene import load_scene

    con = Console(MPI.COMM_WORLD)
    scene = load_scene(resolve(args.scene))
    plan = make_plan(scene, args.variant, args.cache)
    if args.json:
        con.json(plan.to_json())
    else:
        con.out(format_plan(plan))
    return 0
