"""`nomo reduce BODY.toml -o BODY.h5`: a body's modal data file (modes, invariants, interfaces)."""
from __future__ import annotations

import os
import shlex
import sys
import time

from mpi4py import MPI

from core.console import Console
from core.errors import InputError
from core.input_checks import parse_overrides
from core.parallel import run_on_root


def register(sub) -> None:
    """Add `nomo reduce` to the sub-command parsers ``sub``."""
    p = sub.add_parser("reduce", help="reduce a body (body file) to a modal data file (.h5)",
                       description="Eigenmodes and frequency-response modes of a body, orthogonalised and "
                                   "deselected, with the floating-frame invariants, interface motions and "
                                   "reduced matrices, written as a modal data file (docs/modal-data.md). "
                                   "The body file is described in docs/body-files.md.")
    p.add_argument("body", metavar="BODY.toml")
    p.add_argument("-o", "--output", metavar="BODY.h5", help="modal data file (default: BODY.h5 beside the body file)")
    p.add_argument("--exudyn", metavar="BODY.npz", help="also write Exudyn's FFRF reduced-order data "
                                                        "(needs mode_shapes = true)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a body-file value, e.g. --set modes.eigen=12 (repeatable)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(run=run)


def validate(args):
    """All checks that need no mesh (the same on every rank, before any collective)."""
    from reduction.body_file import load_body_file

    if not args.body.endswith(".toml"):
        raise InputError(f"body file '{args.body}': expected a .toml body file (docs/body-files.md)")
    bf = load_body_file(args.body, parse_overrides(args.set))
    out = args.output or os.path.splitext(args.body)[0] + ".h5"
    if not out.endswith(".h5"):
        raise InputError(f"-o {out}: the modal data file is HDF5; give a name ending in .h5")
    if args.exudyn is not None:
        if not args.exudyn.endswith(".npz"):
            raise InputError(f"--exudyn {args.exudyn}: give a name ending in .npz")
        if not bf.mode_shapes:
            raise InputError(f"--exudyn: {args.body} does not store full mode shapes, which Exudyn's markers read; "
                             "add mode_shapes = true under [options]")
    from cli.commands.common import check_fe_places

    check_fe_places((out, "-o"), (args.exudyn, "--exudyn"))
    return bf, out


def run(args) -> int:
    """`nomo reduce`: the body file reduced on COMM_WORLD, the modal data file (and Exudyn file) written."""
    comm = MPI.COMM_WORLD
    con = Console(comm, quiet=args.quiet or args.json)
    bf, out = validate(args)
    from reduction.modal_data import write_modal_data
    from reduction.reduce_body import reduce_body

    cmd = "nomo " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else f"nomo reduce {args.body}"
    red = reduce_body(bf, comm, progress=con.progress, command_line=cmd)
    t = time.perf_counter()
    con.progress(f"writing {out}")
    def write():
        write_modal_data(out, red.data)
        if args.exudyn:
            from reduction.exudyn_export import write_exudyn_npz
            from reduction.modal_data import read_modal_data

            write_exudyn_npz(read_modal_data(out), args.exudyn)

    run_on_root(comm, write, what=f"writing {out}")
    red.timings["file"] = time.perf_counter() - t
    s = dict(red.summary)
    s["modal_data_file"] = out
    if args.exudyn:
        s["exudyn_file"] = args.exudyn
    s["timings_s"] = red.timings
    s["wall_s"] = con.elapsed()
    if args.json:
        con.json(s)
        return 0
    frame = s["frame"] + (f" at {s['frame_interface']}" if s["frame_interface"] else "")
    frame += f" ({'; '.join(s['supports'])})" if s["supports"] else ""
    con.out(f"{bf.source}: {s['n_dofs']} DOFs, {frame} frame, {s['n_modes']} modes on {comm.size} rank(s)")
    for line in s["recipe_steps"]:
        con.out(f"  {line}")
    con.out("  mode  kind              frequency [Hz]  generator")
    for f in s["frequencies_hz"]:
        con.out(f"  {f['index'] + 1:4d}  {f['kind']:<16} {f['frequency_hz']:14.6g}  {f['generator']}")
    if s["dropped"]:
        con.out(f"dropped {len(s['dropped'])}:")
        for d in s["dropped"]:
            con.out(f"  {d['generator']}: {d['reason']}")
    fc = s["frame_coupling"]
    con.out(f"mass {s['mass_kg']:.6g} kg; frame coupling (cosines) translational {fc['translational']:.1e}, "
            f"rotational {fc['rotational']:.1e}")
    con.out(f"modal data: {out}" + (f"; Exudyn: {args.exudyn}" if args.exudyn else ""))
    if args.exudyn and s["frame"] != "buckens":
        con.out(f"note: {s['frame']}-frame modes: Exudyn's gravity load leaves out the moment of the deformation "
                "(Φ_tᵀMΨ ≠ 0); docs/exudyn.md's recipe adds it")
    con.out("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in red.timings.items()) + f"; wall {s['wall_s']:.2f} s"
            + f" (of it form compilation, JIT: {s['jit']['seconds']:.2f} s for {s['jit']['forms']} forms)")
    return 0
