"""`nomo modes`: the lowest eigenfrequencies of a meshed body, mode shapes for ParaView."""
from __future__ import annotations

import os

from mpi4py import MPI

from cli.commands.common import add_material_argument, parse_materials
from core.console import Console
from core.errors import InputError, OutputError


def register(sub) -> None:
    """Add `nomo modes` to the sub-command parsers ``sub``."""
    p = sub.add_parser("modes", help="eigenfrequencies and mode shapes of a mesh (SLEPc)",
                       description="The N lowest eigenfrequencies with vector Lagrange elements of the given "
                                   "degree; free-free when nothing is fixed (the six rigid-body modes are "
                                   "deflated and counted, frequencies_hz holds the elastic modes).")
    p.add_argument("mesh", metavar="FILE.msh")
    add_material_argument(p)
    p.add_argument("--fix", action="append", default=[], metavar="SURFACE",
                   help="clamp this surface patch (all DOFs on it fixed; repeatable)")
    p.add_argument("--support", action="append", default=[], metavar="GROUP[:COMPONENTS]",
                   help="hold components of every node of a physical surface, curve or point, e.g. "
                        "--support edges:uy or --support corner:ux,uz (default all three; repeatable)")
    p.add_argument("--degree", type=int, default=2, help="displacement element degree, 1 or 2 (default 2)")
    p.add_argument("--n", type=int, default=10, help="number of (elastic) modes (default 10)")
    p.add_argument("-o", "--output", metavar="OUT.xdmf",
                   help="mode shapes for ParaView (default: <mesh>-modes.xdmf beside the mesh)")
    p.add_argument("--no-shapes", action="store_true",
                   help="write no mode-shape file (the frequencies only; e.g. when a curved mesh cannot be written)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(run=run)


def validate(args) -> dict:
    """Every check that needs no mesh: done identically on all ranks before any collective."""
    if args.degree not in (1, 2):
        raise InputError(f"--degree {args.degree}: must be 1 or 2")
    if args.n < 1:
        raise InputError(f"--n {args.n}: must be at least 1")
    if not args.mesh.endswith(".msh"):
        raise InputError(f"mesh '{args.mesh}': expected a gmsh .msh file (write one with `nomo mesh NAME -o FILE.msh`)")
    if not os.path.isfile(args.mesh):
        raise InputError(f"mesh '{args.mesh}' does not exist (write one with `nomo mesh NAME -o {args.mesh}`)")
    out = args.output or os.path.splitext(args.mesh)[0] + "-modes.xdmf"
    if not out.endswith(".xdmf"):
        raise InputError(f"-o {out}: mode shapes are written as XDMF; give a name ending in .xdmf")
    supports = []
    for item in args.support:
        name, _, comps = item.partition(":")
        comps = tuple(c.strip() for c in comps.split(",")) if comps.strip() else ("ux", "uy", "uz")
        bad = [c for c in comps if c not in ("ux", "uy", "uz")]
        if not name or bad:
            raise InputError(f"--support {item}: give GROUP[:COMPONENTS] with components from ux, uy, uz, e.g. "
                             "--support edges:uy")
        supports.append((name, comps))
    from cli.commands.common import check_fe_places

    check_fe_places((None if args.no_shapes else out, "-o"))
    return {"materials": parse_materials(args.material), "output": out, "supports": supports}


def resolve_supports(body, given, mesh: str) -> list:
    """(name, components) pairs -> Support values on the body's physical surface, curve or point of that name."""
    from reference.components import Support

    out = []
    for name, comps in given:
        on = next((k for k, have in (("surface", body.surfaces), ("curve", body.curves), ("point", body.points))
                   if name in have), None)
        if on is None:
            raise InputError(f"--support {name}: mesh '{mesh}' has no physical surface, curve or point '{name}' "
                             f"(surfaces: {', '.join(sorted(body.surfaces)) or 'none'}; curves: "
                             f"{', '.join(sorted(body.curves)) or 'none'}; points: "
                             f"{', '.join(sorted(body.points)) or 'none'})")
        out.append(Support(name, comps, "dirichlet", on))
    return out


def run(args) -> int:
    """`nomo modes`: the lowest eigenfrequencies of a mesh on COMM_WORLD, mode shapes written as XDMF."""
    comm = MPI.COMM_WORLD
    con = Console(comm, quiet=args.quiet or args.json)
    checked = validate(args)
    from reduction.modal_analysis import modal_analysis
    from reference.body_mesh import read_msh

    con.progress(f"reading {args.mesh} on {comm.size} rank(s)")
    body = read_msh(args.mesh, comm)
    for name in args.fix:
        if name not in body.surfaces:
            raise InputError(f"--fix {name}: mesh '{args.mesh}' has no surface '{name}' "
                             f"(surfaces: {', '.join(sorted(body.surfaces)) or 'none'})")
    con.progress(f"assembling and solving for {args.n} modes (degree {args.degree}, "
                 f"{'fixed at ' + ', '.join(args.fix + args.support) if args.fix or args.support else 'free-free'})")
    supports = resolve_supports(body, checked["supports"], args.mesh)
    ma = modal_analysis(body, n=args.n, degree=args.degree, materials=checked["materials"],
                        fix=args.fix, supports=supports, progress=con.progress)
    out = None if args.no_shapes else checked["output"]
    shapes_error = _write_shapes(out, body, ma, comm, con) if out else None
    freqs = ma.frequencies_hz
    summary = {
        "mesh": args.mesh,
        "cell_type": body.report.cell_type if body.report else None,
        "degree": args.degree,
        "fixed": list(ma.fixed),
        "frequencies_hz": [float(f) for f in freqs],
        "n_dofs": ma.body.n_dofs,
        "ranks": comm.size,
        "max_residual": float(ma.result.residuals.max()),
        "timings_s": ma.timings,
        "modes_file": None if shapes_error else out,
        "wall_s": con.elapsed(),
    }
    if shapes_error:
        summary["modes_file_error"] = shapes_error
    if not ma.fixed:
        summary["rigid_modes"] = ma.rigid_modes
    if args.json:
        con.json(summary)
    else:
        con.out(f"{args.mesh}: {ma.body.n_dofs} DOFs, degree {args.degree}, "
                + (f"fixed at {', '.join(ma.fixed)}" if ma.fixed else f"free-free ({ma.rigid_modes} rigid-body modes deflated)"))
        con.out(" mode   frequency [Hz]")
        for i, f in enumerate(freqs):
            con.out(f" {i + 1:4d}   {f:14.6g}")
        if out and not shapes_error:
            con.out(f"mode shapes: {out} (open in ParaView; 'time' = mode number)")
        con.out(f"wall time {con.elapsed():.2f} s on {comm.size} rank(s)")
    if shapes_error:
        raise OutputError(f"the mode shapes were not written ({shapes_error}); the frequencies above are complete. "
                          "Rerun with --no-shapes to skip them, with -o in a place with room, or (a badly curved order-2 "
                          "cell, see `nomo info`) remesh finer or with --order 1")
    return 0


def _write_shapes(out: str, body, ma, comm, con) -> str | None:
    """Write the mode shapes to ``out`` (XDMF + .h5, staged); the error message if that failed, else None.

    A failure here (a full disk, a curved cell the XDMF writer's pull-back cannot invert) must not
    lose the solved frequencies: the caller prints the summary first, then reports it.
    """
    from core.files import staged_files
    from reference.dolfinx_compat import write_xdmf

    stem = os.path.splitext(out)[0]
    con.progress(f"writing mode shapes to {out}")
    error = None
    try:
        with staged_files([stem + ".h5", out], comm) as (_, tmp_xdmf):
            funcs = ma.mode_functions()
            write_xdmf(tmp_xdmf, body.mesh, [(float(i + 1), [u]) for i, u in enumerate(funcs)], [])
    except Exception as exc:  # noqa: BLE001 - reported after the summary, with the fix
        error = f"{type(exc).__name__}: {exc}"
    errors = [e for e in comm.allgather(error) if e]
    return errors[0] if errors else None
