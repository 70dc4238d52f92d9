"""`nomo mesh`: write a parametric mesh to a .msh file."""
from __future__ import annotations

from mpi4py import MPI

from core.console import Console
from core.errors import InputError


def register(sub) -> None:
    """Add `nomo mesh` to the sub-command parsers ``sub``."""
    p = sub.add_parser("mesh", help="write a parametric body mesh (gmsh .msh), or mesh a CAD part",
                       description="Builders: bar, plate, panel, yoke, antiroll_bar. `nomo mesh NAME --help-params` "
                                   "lists a builder's dimensions and interface patches. `nomo mesh import "
                                   "PART.step --size H --group NAME=SURFACE_IDS ... -o PART.msh` meshes a CAD "
                                   "part (STEP, IGES, BREP) with named groups (docs/cad.md).")
    p.add_argument("name", metavar="NAME", help="a builder, or `import` followed by the CAD file")
    p.add_argument("cad", nargs="?", metavar="PART.step", help="with `import`: the CAD file (.step .stp .iges "
                                                                ".igs .brep)")
    p.add_argument("--group", action="append", default=[], metavar="NAME=SURFACE_IDS",
                   help="import: a named physical surface (interface or support patch) of those surfaces")
    p.add_argument("--curve-group", action="append", default=[], metavar="NAME=CURVE_IDS",
                   help="import: a named physical curve (edges, for supports)")
    p.add_argument("--point-group", action="append", default=[], metavar="NAME=POINT_IDS",
                   help="import: a named physical point (for supports)")
    p.add_argument("--scale", type=float, default=1.0, help="import: factor on the coordinates after the file's "
                                                              "declared unit is converted to m (default 1)")
    p.add_argument("--volume", default="solid", help="import: the physical volume's (material's) name "
                                                     "(default solid)")
    p.add_argument("--size", type=float, default=None, help="characteristic element size in m")
    p.add_argument("--order", type=int, default=2, help="geometry order of the elements, 1 or 2 (default 2)")
    kind = p.add_mutually_exclusive_group()
    kind.add_argument("--hex", dest="hex", action="store_true", default=None,
                      help="structured hexahedra (extrusion with layers)")
    kind.add_argument("--tet", dest="hex", action="store_false", help="tetrahedra")
    p.add_argument("--layers", type=int, default=None, help="element layers through extruded thicknesses (hex)")
    p.add_argument("--refine", type=float, default=None, help="size factor at interface patches, (0, 1]")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a builder dimension (repeatable)")
    p.add_argument("--help-params", action="store_true", help="list the builder's parameters and patches")
    p.add_argument("-o", "--output", metavar="FILE.msh")
    p.set_defaults(run=run)


def run(args) -> int:
    """`nomo mesh NAME -o FILE.msh`: validate the dimensions and options, build, check and write the mesh."""
    from meshes import registry

    con = Console(MPI.COMM_WORLD)
    if args.name == "import":
        return _import(args, con)
    if args.cad is not None:
        raise InputError(f"nomo mesh {args.name} {args.cad}: a second file only follows `import` "
                         f"(nomo mesh import {args.cad} --size H -o PART.msh)")
    if args.name not in registry.BUILDERS:
        raise InputError(f"unknown mesh '{args.name}' (builders: {', '.join(registry.BUILDERS)})")
    if args.help_params:
        con.out(registry.describe(args.name))
        return 0
    if not args.output:
        raise InputError("give the output file: -o FILE.msh")
    if not args.output.endswith(".msh"):
        raise InputError(f"-o {args.output}: the mesh is written in gmsh format; give a name ending in .msh")
    from cli.commands.common import check_writable_output

    check_writable_output(args.output, "-o")
    params = registry.validate(args.name, registry.parse_sets(args.set))
    options = registry.mesh_options(args.name, args)     # --size, --order, --hex/--tet, --layers, --refine
    con.progress(f"meshing {args.name} ({'hexahedra' if options.hex else 'tetrahedra'}, order {options.order})")
    report = registry.write_mesh(args.name, options, params, args.output)
    from meshes.checks import quality_warning

    poor = quality_warning(report, args.output)
    if poor:
        import warnings

        warnings.warn(poor, stacklevel=1)
    con.out(f"{args.output}: {report.n_nodes} nodes, {report.n_cells} {report.cell_type} cells, "
            f"order {report.order}; volumes: {', '.join(report.volumes)}; surfaces: {', '.join(report.surfaces)}")
    return 0


def _import(args, con) -> int:
    """`nomo mesh import PART.step --size H [--order 2] [--group NAME=IDS ...] -o PART.msh`."""
    from meshes.cad import check_cad_inputs, parse_groups, write_cad_mesh

    if args.cad is None:
        raise InputError("nomo mesh import: give the CAD file, e.g. nomo mesh import part.step --size 0.005 "
                         "--group root=3 -o part.msh")
    for flag, given in (("--hex", args.hex), ("--layers", args.layers), ("--refine", args.refine)):
        if given not in (None, False):
            raise InputError(f"nomo mesh import: {flag} is not available for CAD parts (free tetrahedra at --size)")
    if args.set:
        raise InputError("nomo mesh import: --set sets builder dimensions; a CAD part has none")
    if args.size is None:
        raise InputError("nomo mesh import: give the element size, --size H (m), e.g. --size 0.005")
    if not args.output:
        raise InputError("give the output file: -o PART.msh")
    check_cad_inputs(args.cad, args.size, args.order, args.scale)
    groups = (parse_groups(args.group, 2, "--group") + parse_groups(args.curve_group, 1, "--curve-group")
              + parse_groups(args.point_group, 0, "--point-group"))
    con.progress(f"meshing {args.cad} (tetrahedra, order {args.order}, size {args.size:g} m)")
    report = write_cad_mesh(args.cad, args.output, args.size, args.order, groups, args.scale, args.volume)
    con.out(f"{args.output}: {report.n_nodes} nodes, {report.n_cells} {report.cell_type} cells, "
            f"order {report.order}; volumes: {', '.join(report.volumes)}; surfaces: {', '.join(report.surfaces)}"
            + "".join(f"; {g.name}: {len(g.ids)} {'curve' if g.dim == 1 else 'point'}(s)"
                      for g in groups if g.dim < 2))
    return 0
