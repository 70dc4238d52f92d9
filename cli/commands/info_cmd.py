"""`nomo info`: what a file holds (a .msh mesh, a .h5 modal data file), or the system in use."""
from __future__ import annotations

import os

import numpy as np
from mpi4py import MPI

from cli.commands.common import add_material_argument, parse_materials
from core.console import Console
from core.errors import InputError


def register(sub) -> None:
    """Add `nomo info` to the sub-command parsers ``sub``."""
    p = sub.add_parser("info", help="what a file holds; --system: the libraries in use")
    p.add_argument("file", nargs="?", metavar="FILE")
    p.add_argument("--system", action="store_true", help="BLAS, DOLFINx, PETSc, SLEPc and MPI in use")
    p.add_argument("--scale", type=float, default=1.0, help="CAD files: factor on the coordinates after the "
                                                              "declared unit is converted to m (default 1)")
    add_material_argument(p)
    p.add_argument("--json", action="store_true", help="print JSON on stdout")
    p.set_defaults(run=run)


def run(args) -> int:
    """`nomo info`: describe a .msh or .h5 file, or (--system) the libraries in use."""
    con = Console(MPI.COMM_WORLD, quiet=True)
    if args.system:
        from cli.system_info import format_info, system_info

        info = system_info()
        con.json(info) if args.json else con.out(format_info(info))
        if not args.file:
            return 0
    if not args.file:
        raise InputError("give a FILE to describe (a .msh mesh, a .h5 modal data file) or --system")
    if not os.path.isfile(args.file):
        raise InputError(f"'{args.file}' does not exist")
    if args.file.endswith(".msh"):
        info = mesh_info(args.file, parse_materials(args.material))
        con.json(info) if args.json else con.out(format_mesh_info(info))
        return 0
    from meshes.cad import cad_info, format_cad_info, is_cad_file

    if is_cad_file(args.file):
        info = cad_info(args.file, args.scale)
        con.json(info) if args.json else con.out(format_cad_info(info))
        return 0
    if args.file.endswith(".h5"):
        info = modal_info(args.file)
        con.json(info) if args.json else con.out(format_modal_info(info))
        return 0
    raise InputError(f"'{args.file}': nomo info reads .msh meshes, .h5 modal data files and CAD parts (.step .stp .iges .igs .brep) (got '{os.path.splitext(args.file)[1] or 'no extension'}')")


def mesh_info(path: str, materials=None, comm=MPI.COMM_WORLD) -> dict:
    """Counts, physical groups with areas and volumes, masses, quality of a mesh file."""
    from meshes.checks import quality_warning
    from reference import dolfinx_compat as dfx
    from reference.body_mesh import read_msh
    from reference.elasticity import elastic_body, surface_areas, volume_and_mass

    dfx.check_jit_cache()                 # the volumes and masses compile forms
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
        "curves": {name: {"nodes": int(len(body.group_nodes.get(name, ()))), "elements": int(len(seg)),
                          "length_m": float(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum()) if len(seg) and
                          seg.shape[1] == 2 else _curved_length(seg)} for name, seg in body.curves.items()},
        "points": {name: {"positions_m": np.asarray(xyz).tolist()} for name, xyz in body.points.items()},
        "mass_kg": sum(v[1] for v in vm.values()),
        "quality": {"measure": rep.quality_measure, "worst": rep.worst_quality,
                    "warning": quality_warning(rep, path)},
        "dolfinx": dfx.VERSION,
    }


def _curved_length(seg) -> float:
    """Length of 3-node line elements (end, end, middle) as the two chords through the middle node."""
    if not len(seg):
        return 0.0
    return float(np.linalg.norm(seg[:, 2] - seg[:, 0], axis=1).sum() + np.linalg.norm(seg[:, 1] - seg[:, 2], axis=1).sum())


def format_mesh_info(info: dict) -> str:
    """mesh_info's dict as readable lines: counts, physical volumes and surfaces, mass, quality."""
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
    if info.get("curves"):
        lines.append("physical curves (edges, for supports):")
        for name, c in info["curves"].items():
            lines.append(f"  {name:<20} {c['elements']} line elements, {c['nodes']} nodes, length {c['length_m']:.6g} m")
    if info.get("points"):
        lines.append("physical points (for supports):")
        for name, p in info["points"].items():
            lines.append(f"  {name:<20} " + ", ".join("(" + ", ".join(f"{v:.6g}" for v in x) + ")"
                                                  for x in p["positions_m"]) + " m")
    lines.append(f"mass: {info['mass_kg']:.6g} kg")
    lines.append(f"quality: worst {info['quality']['measure']} = {info['quality']['worst']:.4g}")
    return "\n".join(lines)


def modal_info(path: str) -> dict:
    """Schema, body, modes (kind, frequency, generator), interfaces, datasets with shapes, provenance of a modal data file."""
    import json

    import numpy as np

    from reduction.modal_data import read_modal_data

    data = read_modal_data(path)
    root = data.attrs["/"]
    prov = data.provenance()
    damping = data.attrs.get("/reduced/damping", {})
    return {
        "file": path,
        "schema": root["schema"],
        "body": {k: root.get(k) for k in ("title", "body_file", "frame", "frame_interface", "supports", "cell_type",
                                          "element_degree", "n_nodes", "n_dofs", "normalisation", "created")},
        "mass_kg": float(data["/invariants/mass"]),
        "centre_of_mass_m": np.asarray(data["/invariants/centre_of_mass"]).tolist(),
        "n_modes": data.n_modes,
        "modes": [{"index": i, "kind": k, "frequency_hz": float(f), "generator": str(g)}
                  for i, (k, f, g) in enumerate(zip(data.kinds, data.frequencies_hz, data["/modes/generators"]))],
        "damping": {k: v for k, v in damping.items()},
        "interfaces": {n: {"surface": data.attr(f"/interfaces/{n}", "surface"),
                           "carries": data.attr(f"/interfaces/{n}", "carries"),
                           "point_m": np.asarray(data.attr(f"/interfaces/{n}", "point")).tolist(),
                           "nodes": int(data[f"/interfaces/{n}/nodes"].shape[0])} for n in data.interfaces},
        "geometric_stiffness_cases": data.geometric_stiffness_cases,
        "datasets": {p: list(np.shape(a)) for p, a in sorted(data.datasets.items())},
        "provenance": {k: (json.loads(v) if isinstance(v, str) and k.endswith("_json") else v)
                       for k, v in prov.items() if k not in ("body_file_text", "modes_json")},
    }


def format_modal_info(info: dict) -> str:
    """modal_info's dict as readable lines: body, modes, interfaces, datasets, provenance."""
    b = info["body"]
    frame = b["frame"] + (f" at {b['frame_interface']}" if b.get("frame_interface") else "")
    frame += f" ({b['supports']})" if b.get("supports") else ""
    lines = [f"{info['file']}: {info['schema']}, '{b['title']}' ({b['body_file']})",
             f"body: {b['n_nodes']} nodes, {b['n_dofs']} DOFs, {b['cell_type']} degree {b['element_degree']}, "
             f"{frame} frame, modes {b['normalisation']}-normalised",
             f"mass {info['mass_kg']:.6g} kg, centre of mass {[round(c, 6) for c in info['centre_of_mass_m']]} m",
             f"modes ({info['n_modes']}):", "  mode  kind              frequency [Hz]  generator"]
    for mo in info["modes"]:
        lines.append(f"  {mo['index'] + 1:4d}  {mo['kind']:<16} {mo['frequency_hz']:14.6g}  {mo['generator']}")
    d = info["damping"]
    lines.append("damping: " + (d.get("model", "none") + (f" (alpha {d.get('alpha')}, beta {d.get('beta')})"
                                                          if d.get("model") == "rayleigh" else
                                                          f" (ratio {d.get('ratio')})" if d.get("model") == "modal" else "")))
    lines.append("interfaces:")
    for n, i in info["interfaces"].items():
        lines.append(f"  {n:<16} surface {i['surface']:<16} carries {i['carries']:<15} {i['nodes']} nodes, "
                     f"point {[round(c, 6) for c in i['point_m']]}")
    if info["geometric_stiffness_cases"]:
        lines.append(f"unit geometric stiffness: {len(info['geometric_stiffness_cases'])} cases "
                     f"({', '.join(info['geometric_stiffness_cases'])})")
    lines.append("datasets:")
    for p, shape in info["datasets"].items():
        lines.append(f"  {p:<48} {tuple(shape)}")
    pr = info["provenance"]
    lines.append("provenance:")
    for k in ("mesh_hash", "mesh_hashed", "command_line", "ranks", "versions_json", "frame_coupling"):
        if k in pr:
            lines.append(f"  {k}: {pr[k]}")
    return "\n".join(lines)
