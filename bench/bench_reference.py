"""Wall time of each nodal analysis on the default anti-roll bar and on a panel of
at least 100,000 DOFs, on 1 and 2 ranks, printed side by side in one run.

    .venv/bin/python bench/bench_reference.py [--ranks 1 2] [--panel-size 0.07] [--skip-panel]

Run it alone on the machine: with another process on the 2 cores the 2-rank
timings are meaningless (a 2-rank run measured 1.4x slower than 1 rank that way). Each row is one
`mpirun -n R nomo reference CASE --set analysis.type=...` process, so the
times include start-up, meshing and JIT (the JSON's wall_s is measured
inside nomo from the first line of the command; the mesh is built by the
case each time).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from tests.conftest import _env, mpirun_prefix  # noqa: E402 - same launch flags as the tests

ANTIROLL = [
    ("linear_static", "examples/reference/antiroll_bar_lc3.toml", ["--set", "analysis.type=linear_static"]),
    ("prestressed", "examples/reference/antiroll_bar_lc3.toml", ["--set", "analysis.type=prestressed"]),
    ("buckling", "examples/reference/antiroll_bar_lc3.toml", ["--set", "analysis.type=buckling"]),
    ("nonlinear_static", "examples/reference/antiroll_bar_lc3.toml", []),
    ("transient", "examples/reference/antiroll_bar_lc4.toml", ["--set", "analysis.transient.t_end=0.2"]),
]
PANEL = "bench/cases/panel_reference.toml"
PANEL_ANALYSES = ("linear_static", "prestressed", "buckling", "nonlinear_static", "transient")


def run(case, extra, ranks, out):
    cmd = [sys.executable, "-m", "cli", "reference", case, "-o", out, "--json", "--quiet", *extra]
    if ranks > 1:
        cmd = mpirun_prefix(ranks) + cmd
    proc = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True)
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(proc.stdout)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    p.add_argument("--panel-size", type=float, default=0.058, help="panel element size in m (0.06: 98.6k DOFs, 0.058: 107.7k, Q2 hex)")
    p.add_argument("--skip-panel", action="store_true")
    args = p.parse_args(argv)
    from cli.system_info import format_info, system_info

    print("nomo reference benchmark")
    print(format_info(system_info()))
    print(f"cores {os.cpu_count()}")
    rows = [("antiroll_bar", name, case, extra) for name, case, extra in ANTIROLL]
    if not args.skip_panel:
        rows += [("panel", a, PANEL, ["--set", f"analysis.type={a}", "--set", f"mesh.size={args.panel_size}"])
                 for a in PANEL_ANALYSES]
    header = f"{'body':<13} {'analysis':<17} {'DOFs':>8} " + " ".join(f"{f'{r} rank(s) s':>12}" for r in args.ranks)
    print("\n" + header + (f" {'speed-up':>9}" if len(args.ranks) > 1 else ""))
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        for body, analysis, case, extra in rows:
            times, dofs, errors = [], "?", []
            for r in args.ranks:
                res = run(case, extra, r, os.path.join(tmp, f"{body}-{analysis}-{r}.h5"))
                if "error" in res:
                    times.append(float("nan"))
                    errors.append(f"{r} rank(s): {res['error']}")
                else:
                    times.append(res["wall_s"])
                    dofs = res["n_dofs"]
            line = f"{body:<13} {analysis:<17} {dofs!s:>8} " + " ".join(f"{t:12.2f}" for t in times)
            if len(times) > 1 and times[-1] == times[-1] and times[-1] > 0:
                line += f" {times[0] / times[-1]:9.2f}"
            print(line, flush=True)
            for e in errors:
                print(f"    error: {e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
