"""The solar-array deployment for the paper's four model variants: wall time, latches, hinge spread, Fig. 12.

    python bench/bench_deployment.py [--variants NAME ...] [--mesh-size 0.3] [--t-end 500] [-o bench-deployment]
                                     [--local-error-tol 1e-2] [--reference-dt 0.005]

Each variant (scenes/library/solar_array_deployment.toml [variants]) is reduced (modal data cached
by content hash in OUT/cache, so a rerun times the simulation only) and simulated to t_end with the
scene's fixed step. Printed per variant: the modes per body, the reduction and simulation wall
times, the latch times, the largest hinge spread (max − min of the panel hinge angles), the peaks
of the Fig. 12 outputs (flexible x displacement and y rotation of panel 6's centre marker) and
the integrator's counters. --local-error-tol runs the variants with error-controlled steps (the
scene's dt as the first step; steps, rejections and steps per phase printed); --reference-dt also
runs every variant at that fixed step and prints, side by side, the latch-time differences (s) and
the relative differences of the peaks of hinge spread, cable forces and the Fig. 12 marker outputs
against it. OUT/fig12.png overlays the Fig. 12 histories of all variants (the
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
    ap.add_argument("--local-error-tol", type=float, default=None,
                    help="error-controlled steps with this local error tolerance (default: the scene's fixed dt)")
    ap.add_argument("--reference-dt", type=float, default=None,
                    help="also run each variant at this fixed step and compare with it (e.g. 0.005)")
    args = ap.parse_args(argv)

    path = path_for("solar_array_deployment")
    variants = args.variants or list(load_scene(path).variants)
    over = {} if args.t_end is None else {"t_end": args.t_end}
    ref_over = dict(over, dt=args.reference_dt) if args.reference_dt is not None else None
    if args.local_error_tol is not None:
        over["local_error_tol"] = args.local_error_tol
    body_over = {} if args.mesh_size is None else {"mesh.size": args.mesh_size}
    out = os.path.abspath(args.output)
    os.makedirs(out, exist_ok=True)
    cache = os.path.join(out, "cache")
    print(f"machine: {machine()}")
    print(f"scene: {path}; mesh: {'default' if args.mesh_size is None else f'size {args.mesh_size} m'}")
    rows, hist, compare = [], {}, []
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
        c = s["counters"]
        rows.append({"variant": v, "modes_yoke": modes["yoke"], "modes_panel": modes["panel1"],
                     "reduction_s": t_red, "simulation_s": oc.wall_s, "ms_per_step": s["ms_per_step"],
                     "latched": f"{len(lat)}/{len(s['latch_times_s'])}",
                     "latch_first_s": min(lat) if lat else None, "latch_last_s": max(lat) if lat else None,
                     "spread_max_deg": sp.get("max_deg"), "spread_final_deg": sp.get("final_deg"),
                     "ex_peak_um": 1e6 * abs(s["peaks"]["panel6.centre.ex"]["value"]),
                     "ery_peak_urad": 1e6 * abs(s["peaks"]["panel6.centre.ery"]["value"]),
                     "steps": s["counters"]["steps"], "newton": s["counters"]["newton_iterations"],
                     "rejected": c["rejected_steps"], "error_rejections": c.get("error_rejections", 0),
                     "floor_steps": c.get("floor_steps", 0), "min_step": c.get("min_step"),
                     "max_step": c.get("max_step"), "max_g": s["drift"]["max_constraint"],
                     "phase_steps": [(p["ended_by"], p["steps"]) for p in s.get("phases", [])]})
        print(json.dumps(rows[-1], default=float), flush=True)
        if ref_over is not None:
            print(f"{v}: the fixed-step reference, dt = {args.reference_dt:g} s", flush=True)
            ref = run_scene(path, os.path.join(out, v + "-reference"), comm=MPI.COMM_WORLD, variant=v, cache=cache,
                            overrides=ref_over, body_overrides=body_over, progress=None)
            compare.append(_compare(v, s, ref.outcome.summary, ref.outcome.wall_s))
            print(json.dumps(compare[-1], default=float), flush=True)

    print()
    print(f"{'variant':<20} {'modes y/p':>9} {'reduce s':>9} {'simulate s':>10} {'ms/step':>8} {'latched':>7} "
          f"{'latch s':>15} {'spread deg':>10} {'|ex| um':>8} {'|ery| urad':>10} {'rejected':>8}")
    for r in rows:
        lt = "-" if r["latch_first_s"] is None else f"{r['latch_first_s']:.1f}-{r['latch_last_s']:.1f}"
        sp = "-" if r["spread_max_deg"] is None else f"{r['spread_max_deg']:.2f}"
        print(f"{r['variant']:<20} {r['modes_yoke']:>4}/{r['modes_panel']:<4} {r['reduction_s']:9.1f} "
              f"{r['simulation_s']:10.1f} {r['ms_per_step']:8.2f} {r['latched']:>7} {lt:>15} {sp:>10} "
              f"{r['ex_peak_um']:8.3f} {r['ery_peak_urad']:10.2f} {r['rejected']:8d}")
    if any(r["phase_steps"] for r in rows):
        print("\nsteps per phase (the runs between events; the event that ended each):")
        for r in rows:
            print(f"  {r['variant']:<20} {r['steps']:6d} steps ({r['error_rejections']} rejected for the error, "
                  f"{r['floor_steps']} at the floor), "
                  + ", ".join(f"{n}: {e or 'end'}" for e, n in r["phase_steps"]))
    if compare:
        print(f"\nagainst the fixed-step reference dt = {args.reference_dt:g} s (relative differences of the peaks):")
        print(f"{'variant':<20} {'ref s':>8} {'latch dt s':>10} {'spread':>8} {'cables':>8} {'ex':>8} {'ery':>8}")
        for r in compare:
            print(f"{r['variant']:<20} {r['reference_s']:8.1f} {r['latch_dt_s']:10.4f} {r['spread']:8.2%} "
                  f"{r['cables']:8.2%} {r['ex']:8.2%} {r['ery']:8.2%}")
    with open(os.path.join(out, "table.json"), "w") as fh:
        json.dump({"machine": machine(), "rows": rows, "against_reference": compare}, fh, indent=2, default=float)
    _plot(hist, os.path.join(out, "fig12.png"))
    print(f"\nplots: {os.path.join(out, 'fig12.png')}, per-variant results in {out}/<variant>/")
    return 0


def _compare(variant: str, s: dict, ref: dict, ref_wall_s: float) -> dict:
    """Latch-time difference (max over the hinges, s; inf if one run latched where the other did not) and the
    relative peak differences (hinge spread; cable forces: the worst run; the Fig. 12 marker outputs)."""
    lat = [abs(a - ref["latch_times_s"][k]) if (a is not None and ref["latch_times_s"][k] is not None)
           else (0.0 if a is None and ref["latch_times_s"][k] is None else float("inf"))
           for k, a in s["latch_times_s"].items()]

    def rel(a, b):
        return abs(a - b) / abs(b) if b else abs(a - b)

    cables = [rel(p["value"], ref["peaks"][k]["value"]) for k, p in s["peaks"].items() if k.startswith("cable.")]
    sp, sp_ref = (s["hinge_spread"] or {}).get("max_deg"), (ref["hinge_spread"] or {}).get("max_deg")
    return {"variant": variant, "reference_s": ref_wall_s, "latch_dt_s": max(lat, default=0.0),
            "spread": rel(sp, sp_ref) if sp is not None and sp_ref is not None else float("nan"),
            "cables": max(cables, default=0.0),
            "ex": rel(s["peaks"]["panel6.centre.ex"]["value"], ref["peaks"]["panel6.centre.ex"]["value"]),
            "ery": rel(s["peaks"]["panel6.centre.ery"]["value"], ref["peaks"]["panel6.centre.ery"]["value"])}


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
