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
    "study": ("bench_study.py", ["-o", "{out}"], ["--only", "A", "first 10 em", "-o", "{out}"]),
}


def machine() -> str:
    """The processor, cores, memory, load, and the stack the benchmarks run on (DOLFINx, PETSc, BLAS ...)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    memory = "?"
    try:
        with open("/proc/meminfo") as f:
            kb = next(int(line.split()[1]) for line in f if line.startswith("MemTotal"))
        memory = f"{kb / 2**20:.1f} GiB"
    except (OSError, StopIteration, ValueError):
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [f"{cpu}, {os.cpu_count()} cores, {memory} memory, load average {load:.2f}"]
    try:
        sys.path.insert(0, ROOT)
        from cli.system_info import format_info, system_info

        lines.append(format_info(system_info()))
    except Exception as exc:  # noqa: BLE001 - the header must not stop the benchmarks
        lines.append(f"(stack versions unavailable: {type(exc).__name__}: {exc})")
    return "\n".join(lines)


def _relative(arg: str) -> str:
    """A path inside the repository as the user types it from its root; anything else unchanged."""
    return os.path.relpath(arg, ROOT) if os.path.isabs(arg) and arg.startswith(ROOT + os.sep) else arg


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
        rows.append((name, rc, time.perf_counter() - t0, cmd))
    print("\n==== summary")
    for name, rc, wall, _ in rows:
        print(f"{name:<12} {'ok' if rc == 0 else f'FAILED (exit {rc})':<18} {wall:8.1f} s")
    print("\nrerun one of them alone (from the repository root):")
    for name, _, _, cmd in rows:
        print(f"  {name:<12} {' '.join(_relative(c) for c in cmd)}")
    return 0 if all(rc == 0 for _, rc, _, _ in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
