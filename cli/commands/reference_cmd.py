"""`nomo reference CASE.toml -o OUT.h5 [--json]`: a nodal reference solution."""
from __future__ import annotations

import os
import shlex
import sys

from mpi4py import MPI

from core.console import Console
from core.errors import InputError, NumericalError
from core.input_checks import parse_overrides


def register(sub) -> None:
    """Add `nomo reference` to the sub-command parsers ``sub``."""
    p = sub.add_parser("reference", help="a nodal reference solution of a case file",
                       description="Linear static (A), prestressed and buckling (B), geometrically nonlinear "
                                   "static, or transient, as the case's [analysis] type says (docs/case-files.md).")
    p.add_argument("case", metavar="CASE.toml")
    p.add_argument("-o", "--output", metavar="OUT.h5", help="result file (default: CASE.h5 beside the case)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case value, e.g. --set analysis.steps=20 (repeatable)")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(run=run)


def run(args) -> int:
    """`nomo reference`: the case's nodal analysis on COMM_WORLD, the result file written."""
    from core.files import staged_files
    from reference.analyses import check_options, runner
    from reference.case import load_case
    from reference.dolfinx_compat import versions
    from reference.model import build_model
    from reference.results import IncompleteAnalysis, write_results

    comm = MPI.COMM_WORLD
    con = Console(comm, quiet=args.quiet or args.json)
    out = args.output or os.path.splitext(args.case)[0] + ".h5"
    if not out.endswith(".h5"):
        raise InputError(f"-o {out}: results are HDF5; give a name ending in .h5")
    case = load_case(args.case, parse_overrides(args.set, example="analysis.steps=20"))
    check_options(case)                       # the analysis's options, before any meshing or assembly
    from cli.commands.common import check_fe_places

    check_fe_places((out, "-o"))
    con.progress(f"{args.case}: {case.analysis}, building the model on {comm.size} rank(s)")
    model = build_model(case, comm)
    model.output_path = out
    failed = None
    try:
        result = runner(case.analysis)(model, progress=con.progress)
    except IncompleteAnalysis as exc:
        # A transient that failed part way: write what it computed (marked incomplete), then fail.
        failed, result = exc, exc.result
    summary = {
        "case": args.case,
        "analysis": case.analysis,
        "interfaces": result.final_interfaces(),
        **result.summary,
        "n_dofs": model.n_dofs,
        "ranks": comm.size,
        "wall_s": con.elapsed(),
    }
    meta = {"n_dofs": model.n_dofs, "ranks": comm.size, "wall_s": summary["wall_s"],
            "case_toml": open(args.case).read(), "versions": versions(),
            "command": " ".join(shlex.quote(a) for a in sys.argv)}
    with staged_files([out], comm) as (tmp,):
        if comm.rank == 0:
            write_results(tmp, result, meta)
    summary["output"] = out
    if failed is not None:
        raise NumericalError(f"{failed} Written to {out} (summary: complete = false, t_last = "
                             f"{result.summary.get('t_last')} s).")
    if args.json:
        con.json(summary)
    else:
        con.out(f"{args.case}: {case.analysis}, {model.n_dofs} DOFs on {comm.size} rank(s), {summary['wall_s']:.2f} s")
        for name, m in summary["interfaces"].items():
            con.out(f"  {name:<12} u = [{', '.join(f'{v: .6e}' for v in m['u'])}] m   "
                    f"rot = [{', '.join(f'{v: .6e}' for v in m['rot'])}] rad")
        for key in ("buckling_factors", "load_factor", "newton_iterations"):
            if key in summary:
                con.out(f"  {key}: {summary[key]}")
        con.out(f"results: {out}")
    return 0
