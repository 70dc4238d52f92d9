"""A static study serially and with `--parallel variants` on 2 ranks, side by side in one run.

    .venv/bin/python bench/bench_study.py [--study scenes/library/studies/antiroll_bar_static.toml] [--only NAME ...]
                                          [-o out/bench/study]

Target (the studies issue): on this 2-core machine the anti-roll bar's static study with
`--parallel variants` on 2 ranks takes at most 0.65x the serial wall time. Both runs start from
empty output folders (nothing cached), so each computes the reference, every reduction and every
solve; the reference runs on all ranks in both. The two tables must agree to round-off: the same
solves on another partition (the bound is loose, 1e-6 of each error, far above the κ·ε of these
solves and far below any modelling difference). Run it alone on the machine: with another process
on the 2 cores the 2-rank figure means nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from tests.conftest import _env, mpirun_prefix  # noqa: E402 - the tests' launch flags

TARGET = 0.65


def run(study, out, ranks, only):
    if os.path.exists(out):
        shutil.rmtree(out)
    cmd = [sys.executable, "-m", "cli", "study", study, "-o", out, "--json", "--quiet"]
    if only:
        cmd += ["--only", *only]
    if ranks > 1:
        cmd = mpirun_prefix(ranks) + cmd + ["--parallel", "variants"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"bench_study: {' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout), wall, cmd


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--study", default=os.path.join(ROOT, "scenes", "library", "studies", "antiroll_bar_static.toml"))
    p.add_argument("--only", nargs="+", metavar="VARIANT",
                   help="these variants only (default: every variant that simulates no scene)")
    p.add_argument("-o", "--output", default=os.path.join(ROOT, "out", "bench", "study"))
    args = p.parse_args(argv)
    from cli.system_info import format_info, system_info
    from scenes.study.schema import load_study

    if not args.only:       # the variants that simulate no scene: `--parallel variants` refuses scene runs
        args.only = [v.name for v in load_study(args.study).variants if v.scene is None and not v.scenes
                     and v.kind != "scene"]

    load = os.getloadavg()[0]
    print(f"nomo study benchmark: {os.path.relpath(args.study, ROOT)}, cores {os.cpu_count()}, load average {load:.2f}")
    print(format_info(system_info()))
    one, t1, cmd1 = run(args.study, os.path.join(args.output, "serial"), 1, args.only)
    two, t2, cmd2 = run(args.study, os.path.join(args.output, "parallel"), 2, args.only)
    print(f"\n{'run':<34} {'wall s':>8}  {'variants':>8}  command")
    print(f"{'serial, 1 rank':<34} {t1:8.1f}  {len(one['variants']):8d}  {' '.join(cmd1[1:])}")
    print(f"{'--parallel variants, 2 ranks':<34} {t2:8.1f}  {len(two['variants']):8d}  {' '.join(cmd2)}")
    ratio = t2 / t1
    print(f"2 ranks / 1 rank: {ratio:.2f} (target <= {TARGET}: {'ok' if ratio <= TARGET else 'MISSED'})")
    worst = 0.0
    for a, b in zip(one["variants"], two["variants"]):
        if a["status"] == b["status"] == "ok":
            worst = max(worst, abs(a["error"] - b["error"]) / max(a["error"], 1e-300))
    same = worst <= 1e-6
    print(f"tables agree: largest relative change of a variant's error {worst:.1e} ({'ok' if same else 'DIFFER'})")
    ref = sum(two["reference"]["cost"].get(k, 0.0) for k in ("once_s", "per_run_s"))
    print(f"reference (all ranks) in the 2-rank run: {ref:.1f} s of {t2:.1f} s")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
