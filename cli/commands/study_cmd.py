"""`nomo study STUDY.toml -o DIR`: a reference and model variants side by side — errors, costs, Pareto plot."""
from __future__ import annotations

import os

from mpi4py import MPI

from core.console import Console
from core.errors import InputError


def register(sub) -> None:
    """Add `nomo study` to the sub-command parsers ``sub``."""
    p = sub.add_parser("study", help="nodal and modal variants against one reference: errors, costs, Pareto plot",
                       description="Runs the study's reference (each case's nodal analysis) and each variant once "
                                   "(nodal: the case with another analysis; modal: the body reduced once, then each "
                                   "case solved on the reduced body, or, in a transient study, the variant's scene "
                                   "simulated), compares the interface motions (or their histories) and writes "
                                   "DIR/table.md, DIR/table.csv, DIR/pareto.png and DIR/summary.json. Each "
                                   "variant's result is kept in DIR/variants/: a rerun computes only what is "
                                   "missing or changed (docs/studies.md).")
    p.add_argument("study", metavar="STUDY.toml", help="a study file or a library study name (antiroll_bar_static)")
    p.add_argument("-o", "--output", metavar="DIR", help="results folder (default: ./<study>)")
    p.add_argument("--only", nargs="+", metavar="VARIANT", help="run these variants only (the reference always)")
    p.add_argument("--parallel", choices=("none", "variants"), default="none",
                   help="under mpirun: 'variants' splits the ranks into groups that run the variants side by "
                        "side (the reference on all ranks); default: every variant on all ranks in turn")
    p.add_argument("--reference-only", action="store_true",
                   help="run the reference only (a batch job's first step; the variants then reuse it)")
    p.add_argument("--collect", action="store_true",
                   help="compute nothing: the table from the finished results in DIR (a batch job's last step); "
                        "missing variants are listed")
    p.add_argument("--list", action="store_true", help="print the variant names, one per line, and stop")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(run=run)


def run(args) -> int:
    """`nomo study`: the study run on COMM_WORLD; the table printed (or the JSON summary)."""
    from scenes.library import resolve_study
    from scenes.study.report import closing_lines, table_rows
    from scenes.study.run import run_study
    from scenes.study.schema import load_study

    comm = MPI.COMM_WORLD
    con = Console(comm, quiet=args.quiet or args.json)
    path = resolve_study(args.study)
    study = load_study(path).only(args.only)               # every input checked before any work
    if args.list:
        for v in study.variants:
            con.out(v.name)
        return 0
    if args.reference_only and (args.only or args.collect):
        raise InputError("--reference-only runs the reference alone: drop --only / --collect")
    if args.reference_only:
        study = study.without_variants()
    out = os.path.abspath(args.output or os.path.splitext(os.path.basename(path))[0])
    if os.path.exists(out) and not os.path.isdir(out):
        raise InputError(f"-o {args.output}: exists and is not a folder; give a folder for the study's results")
    con.progress(f"{args.study}: reference + {len(study.variants)} variant(s), {len(study.cases)} case(s), "
                 f"{comm.size} rank(s) -> {out}")
    summary = run_study(study, out, comm=comm, parallel_variants=args.parallel == "variants", collect=args.collect,
                        progress=con.progress)
    if args.json:
        con.json(summary)
        return 1 if summary["failed"] else 0
    header, rows = table_rows(summary)
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    con.out("  ".join(str(h).ljust(w) for h, w in zip(header, widths)))
    for r in rows:
        con.out("  ".join(str(x).ljust(w) for x, w in zip(r, widths)))
    con.out(f"Pareto front: {', '.join(summary['pareto_front'])}")
    for line in closing_lines(summary):
        con.out(line)
    if summary["failed"]:
        con.out(f"failed: {', '.join(summary['failed'])} (summary.json has their errors)")
    plots = ", ".join(summary.get("history_plots", []))
    con.out(f"results: {out} (table.md, table.csv, pareto.png, summary.json{', ' + plots if plots else ''})")
    return 1 if summary["failed"] else 0
