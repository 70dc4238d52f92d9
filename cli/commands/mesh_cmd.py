"""`nomo mesh`: write a parametric mesh to a .msh file."""
from __future__ import annotations

from mpi4py import MPI

from core.console import Console
from core.errors import InputError


def register(sub) -> None:
    """Add `nomo mesh` to the sub-command parsers ``sub``."""
    p = sub.add_parser("mesh", help="write a parametric body mesh (gmsh .msh)",
                       description="Builders: bar, plate, panel, yoke, antiroll_bar. `nomo mesh NAME --help-params` "
                                   "lists a builder's dimensions and interface patches.")
    p.add_argument("name", metavar="NAME")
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
