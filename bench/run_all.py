"""Every benchmark of bench/, one after the other, each printing its own figures and the machine.

    .venv/bin/python bench/run_all.py [--quick] [--only NAME ...] [-o out/bench]

`make bench` runs this. Each benchmark runs as its own process (so one that fails does not stop the
others) with its output folder under OUT; the run ends with a table of what passed, failed and how
long each took. Run it alone on the machine: the benchmarks time themselves, and with another process
on the 2 cores the 2-rank figures mean nothing. --quick passes each benchmark's smoke-size option
(where it has one) for a run of minutes instead of an hour.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# name: (script, full-run arguments, quick-run arguments); "{out}" is the benchmark's output folder.
BENCHMARKS = {
    "reference": ("bench_reference.py", [], ["--skip-panel"]),
    "reduction": ("bench_reduction.py", [], ["--quick"]),
    "exudyn": ("bench_exudyn.py", ["-o", "{out}"], ["--quick", "-o", "{out}"]),
    "deployment": ("bench_deployment.py", ["-o", "{out}"], ["--mesh-size", "0.3", "--t-end", "20", "-o", "{out}"]),
}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, load average {load:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="each benchmark's smoke-size run")
    ap.add_argument("--only", nargs="+", choices=sorted(BENCHMARKS), metavar="NAME",
                    help=f"run these only ({', '.join(BENCHMARKS)})")
    ap.add_argument("-o", "--output", default=os.path.join(ROOT, "out", "bench"),
                    help="folder for the benchmarks' outputs (default: out/bench/)")
    args = ap.parse_args(argv)
    names = args.only or list(BENCHMARKS)
    print(f"nomo benchmarks ({'quick' if args.quick else 'full'}): {', '.join(names)}\nmachine: {machine()}",
          flush=True)
    rows = []
    for name in names:
        script, full, quick = BENCHMARKS[name]
        out = os.path.join(args.output, name)
        extra = [a.format(out=out) for a in (quick if args.quick else full)]
        cmd = [sys.executable, os.path.join(ROOT, "bench", script), *extra]
        print(f"\n==== {name}: {' '.join(cmd)}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call(cmd, cwd=ROOT)
        rows.append((name, rc, time.perf_counter() - t0))
    print("\n==== summary")
    for name, rc, wall in rows:
        print(f"{name:<12} {'ok' if rc == 0 else f'FAILED (exit {rc})':<18} {wall:8.1f} s")
    return 0 if all(rc == 0 for _, rc, _ in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
