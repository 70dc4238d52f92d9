"""`nomo demo`: the main job end to end on built-in defaults.

Until the multibody simulation exists this is: the system header, the
default meshes (panel, yoke, anti-roll bar), and a free-free modal analysis
of the default solar-array panel with its frequencies printed and mode
shapes written for ParaView.
"""
from __future__ import annotations

import json
import os

from mpi4py import MPI

from scenes.console import Console

DEFAULT_BODIES = ("panel", "yoke", "antiroll_bar")
N_MODES = 12


def register(sub) -> None:
    p = sub.add_parser("demo", help="the main job end to end on built-in defaults")
    p.add_argument("-o", "--output", default="demo-output", metavar="DIR", help="output folder (default demo-output)")
    p.add_argument("--n", type=int, default=N_MODES, help=f"panel modes to compute (default {N_MODES})")
    p.set_defaults(run=run)


def run(args) -> int:
    from meshes import registry
    from reduction.modal_analysis import modal_analysis
    from reference.body_mesh import read_msh
    from reference.dolfinx_compat import write_xdmf
    from scenes.outputs import staged_files
    from scenes.system_info import format_info, system_info

    comm = MPI.COMM_WORLD
    con = Console(comm)
    con.out("nomo demo: default meshes and a modal analysis of the default solar-array panel")
    con.out(format_info(system_info()))
    con.out()
    out = os.path.abspath(args.output)
    if comm.rank == 0:
        os.makedirs(out, exist_ok=True)
    comm.Barrier()
    meshes = {}
    for name in DEFAULT_BODIES:
        path = os.path.join(out, f"{name}.msh")
        options = registry.default_options(name)
        con.progress(f"meshing {name} ({'hexahedra' if options.hex else 'tetrahedra'}, order {options.order})")
        if comm.rank == 0:
            rep = registry.write_mesh(name, options, {}, path)
            con.out(f"{path}: {rep.n_nodes} nodes, {rep.n_cells} {rep.cell_type} cells; "
                    f"surfaces: {', '.join(rep.surfaces)}")
        comm.Barrier()
        meshes[name] = path
    con.progress("free-free modal analysis of the panel")
    body = read_msh(meshes["panel"], comm)
    ma = modal_analysis(body, n=args.n, degree=2, progress=con.progress)
    xdmf = os.path.join(out, "panel-modes.xdmf")
    with staged_files([os.path.join(out, "panel-modes.h5"), xdmf], comm) as (_, tmp):
        write_xdmf(tmp, body.mesh, [(float(i + 1), [u]) for i, u in enumerate(ma.mode_functions())])
    freqs = [float(f) for f in ma.frequencies_hz]
    con.out()
    con.out(f"panel: {ma.body.n_dofs} DOFs (degree 2), free-free, {ma.rigid_modes} rigid-body modes deflated")
    con.out(" mode   frequency [Hz]")
    for i, f in enumerate(freqs):
        con.out(f" {i + 1:4d}   {f:12.4f}")
    summary = {"meshes": meshes, "panel_frequencies_hz": freqs, "panel_n_dofs": ma.body.n_dofs,
               "rigid_modes": ma.rigid_modes, "modes_file": xdmf, "ranks": comm.size, "wall_s": con.elapsed()}
    if comm.rank == 0:
        with staged_files([os.path.join(out, "summary.json")], MPI.COMM_SELF) as (tmp,):
            with open(tmp, "w") as fh:
                json.dump(summary, fh, indent=2)
    con.out(f"mode shapes: {xdmf} (ParaView: 'time' = mode number); summary: {os.path.join(out, 'summary.json')}")
    con.out(f"wall time {con.elapsed():.1f} s")
    return 0
