"""The solar-array deployment for the paper's four model variants: wall time, latches, hinge spread, Fig. 12.

    python bench/bench_deployment.py [--variants NAME ...] [--mesh-size 0.3] [--t-end 500] [-o bench-deployment]

Each variant (scenes/library/solar_array_deployment.toml [variants]) is reduced (modal data cached
by content hash in OUT/cache, so a rerun times the simulation only) and simulated to t_end with the
scene's fixed step. Printed per variant: the modes per body, the reduction and simulation wall
times, the latch times, the largest hinge spread (max − min of the panel hinge angles), the peaks
of the Fig. 12 outputs (flexible x displacement and y rotation of panel 6's centre marker) and
the integrator's counters. OUT/fig12.png overlays the Fig. 12 histories of all variants (the
paper's Fig. 12 compares its models the same way); OUT/<variant>/ holds each run's results.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def machine() -> str:
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def main(argv=None) -> int:
    from mpi4py import MPI

    from scenes.library import path_for
    from scenes.run import run_scene
    from scenes.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", nargs="+", default=None, help="variant names (default: all four)")
    ap.add_argument("--mesh-size", type=float, default=None, help="body-file mesh.size for yoke and panels "
                                                                  "(default: the body files' default meshes)")
    ap.add_argument("--t-end", type=float, default=None, help="simulated time (default: the scene's 500 s)")
    ap.add_argument("-o", "--output", default="bench-deployment")
    args = ap.parse_args(argv)

    path = path_for("solar_array_deployment")
    variants = args.variants or list(load_scene(path).variants)
    over = {} if args.t_end is None else {"t_end": args.t_end}
    body_over = {} if args.mesh_size is None else {"mesh.size": args.mesh_size}
    out = os.path.abspath(args.output)
    os.makedirs(out, exist_ok=True)
    cache = os.path.join(out, "cache")
    print(f"machine: {machine()}")
    print(f"scene: {path}; mesh: {'default' if args.mesh_size is None else f'size {args.mesh_size} m'}")
    rows, hist = [], {}
    for v in variants:
        print(f"{v}: reducing what the cache lacks, then simulating", flush=True)
        run = run_scene(path, os.path.join(out, v), comm=MPI.COMM_WORLD, variant=v, cache=cache, overrides=over,
                        body_overrides=body_over, progress=lambda m: print(f"  [{v}] {m}", flush=True)
                        if "case " not in m else None, progress_every_s=60.0)
        t_red, oc = run.reduction_s, run.outcome
        modes = {b: oc.setup.bodies[b].n_modes for b in ("yoke", "panel1")}
        print(f"{v}: yoke {modes['yoke']} modes, panels {modes['panel1']} modes; simulated {oc.setup.scene.t_end:g} s",
              flush=True)
        s = oc.summary
        res = oc.result
        hist[v] = (res.t, res.outputs.get("panel6.centre.ex"), res.outputs.get("panel6.centre.ery"))
        lat = [x for x in s["latch_times_s"].values() if x is not None]
        sp = s["hinge_spread"] or {}
        rows.append({"variant": v, "modes_yoke": modes["yoke"], "modes_panel": modes["panel1"],
                     "reduction_s": t_red, "simulation_s": oc.wall_s, "ms_per_step": s["ms_per_step"],
                     "latched": f"{len(lat)}/{len(s['latch_times_s'])}",
                     "latch_first_s": min(lat) if lat else None, "latch_last_s": max(lat) if lat else None,
                     "spread_max_deg": sp.get("max_deg"), "spread_final_deg": sp.get("final_deg"),
                     "ex_peak_um": 1e6 * abs(s["peaks"]["panel6.centre.ex"]["value"]),
                     "ery_peak_urad": 1e6 * abs(s["peaks"]["panel6.centre.ery"]["value"]),
                     "steps": s["counters"]["steps"], "newton": s["counters"]["newton_iterations"],
                     "rejected": s["counters"]["rejected_steps"], "max_g": s["drift"]["max_constraint"]})
        print(json.dumps(rows[-1], default=float), flush=True)

    print()
    print(f"{'variant':<20} {'modes y/p':>9} {'reduce s':>9} {'simulate s':>10} {'ms/step':>8} {'latched':>7} "
          f"{'latch s':>15} {'spread deg':>10} {'|ex| um':>8} {'|ery| urad':>10} {'rejected':>8}")
    for r in rows:
        lt = "-" if r["latch_first_s"] is None else f"{r['latch_first_s']:.1f}-{r['latch_last_s']:.1f}"
        sp = "-" if r["spread_max_deg"] is None else f"{r['spread_max_deg']:.2f}"
        print(f"{r['variant']:<20} {r['modes_yoke']:>4}/{r['modes_panel']:<4} {r['reduction_s']:9.1f} "
              f"{r['simulation_s']:10.1f} {r['ms_per_step']:8.2f} {r['latched']:>7} {lt:>15} {sp:>10} "
              f"{r['ex_peak_um']:8.3f} {r['ery_peak_urad']:10.2f} {r['rejected']:8d}")
    with open(os.path.join(out, "table.json"), "w") as fh:
        json.dump({"machine": machine(), "rows": rows}, fh, indent=2, default=float)
    _plot(hist, os.path.join(out, "fig12.png"))
    print(f"\nplots: {os.path.join(out, 'fig12.png')}, per-variant results in {out}/<variant>/")
    return 0


def _plot(hist, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for v, (t, ex, ery) in hist.items():
        if ex is not None:
            ax[0].plot(t, 1e6 * np.asarray(ex), lw=0.8, label=v)
        if ery is not None:
            ax[1].plot(t, 1e6 * np.asarray(ery), lw=0.8, label=v)
    ax[0].set_ylabel("panel 6 centre, flexible x [µm]")
    ax[1].set_ylabel("panel 6 centre, flexible rot. y [µrad]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("solar-array deployment: the paper's Fig. 12 for the four model variants")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
