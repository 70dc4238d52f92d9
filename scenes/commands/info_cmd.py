"""`nomo info`: what a file holds (a mesh now; modal data files later), or the system in use."""
from __future__ import annotations

import os

from mpi4py import MPI

from meshes.errors import InputError
from scenes.commands.common import add_material_argument, parse_materials
from scenes.console import Console


def register(sub) -> None:
    p = sub.add_parser("info", help="what a file holds; --system: the libraries in use")
    p.add_argument("file", nargs="?", metavar="FILE")
    p.add_argument("--system", action="store_true", help="BLAS, DOLFINx, PETSc, SLEPc and MPI in use")
    add_material_argument(p)
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.set_defaults(run=run)


def run(args) -> int:
    con = Console(MPI.COMM_WORLD, quiet=True)
    if args.system:
        from scenes.system_info import format_info, system_info

        info = system_info()
        con.json(info) if args.json else con.out(format_info(info))
        if not args.file:
            return 0
    if not args.file:
        raise InputError("give a FILE to describe (a .msh mesh) or --system")
    if not os.path.isfile(args.file):
        raise InputError(f"'{args.file}' does not exist")
    if args.file.endswith(".msh"):
        info = mesh_info(args.file, parse_materials(args.material))
        con.json(info) if args.json else con.out(format_mesh_info(info))
        return 0
    raise InputError(f"'{args.file}': nomo info reads .msh meshes (got '{os.path.splitext(args.file)[1] or 'no extension'}')")


def mesh_info(path: str, materials=None, comm=MPI.COMM_WORLD) -> dict:
    """Counts, physical groups with areas and volumes, masses, quality of a mesh file."""
    from reference import dolfinx_compat as dfx
    from reference.body_mesh import read_msh
    from reference.elasticity import elastic_body, surface_areas, volume_and_mass

    body = read_msh(path, comm)
    rep = body.report
    dofs = {}
    vm = None
    for degree in (1, 2):
        eb = elastic_body(body, degree=degree, materials=materials)
        dofs[f"vector_degree_{degree}"] = eb.n_dofs
        if vm is None:
            vm = volume_and_mass(eb)
            mats = {name: {"E": m.E, "nu": m.nu, "rho": m.rho, "name": m.name} for name, m in eb.materials.items()}
    areas = surface_areas(body)
    return {
        "file": path,
        "nodes": rep.n_nodes,
        "cells": rep.n_cells,
        "cell_type": rep.cell_type,
        "geometry_order": rep.order,
        "dofs": dofs,
        "volumes": {name: {"tag": tag, "volume_m3": vm[name][0], "mass_kg": vm[name][1],
                           "material": mats[name]} for name, tag in body.volumes.items()},
        "surfaces": {name: {"tag": tag, "area_m2": areas[name]} for name, tag in body.surfaces.items()},
        "mass_kg": sum(v[1] for v in vm.values()),
        "quality": {"measure": rep.quality_measure, "worst": rep.worst_quality},
        "dolfinx": dfx.VERSION,
    }


def format_mesh_info(info: dict) -> str:
    lines = [
        f"{info['file']}: {info['nodes']} nodes, {info['cells']} {info['cell_type']} cells "
        f"(geometry order {info['geometry_order']})",
        f"DOFs: {info['dofs']['vector_degree_1']} (vector degree 1), {info['dofs']['vector_degree_2']} (degree 2)",
        "physical volumes:",
    ]
    for name, v in info["volumes"].items():
        m = v["material"]
        lines.append(f"  {name:<20} tag {v['tag']:<4} {v['volume_m3']:.6e} m^3  {v['mass_kg']:.6g} kg  "
                     f"(E {m['E']:.3g} Pa, nu {m['nu']}, rho {m['rho']} kg/m^3)")
    lines.append("physical surfaces (interface patches):")
    for name, s in info["surfaces"].items():
        lines.append(f"  {name:<20} tag {s['tag']:<4} {s['area_m2']:.6e} m^2")
    lines.append(f"mass: {info['mass_kg']:.6g} kg")
    lines.append(f"quality: worst {info['quality']['measure']} = {info['quality']['worst']:.4g}")
    return "\n".join(lines)
