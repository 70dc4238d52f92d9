"""Case files (TOML): what a nodal reference solution is computed for.

A case names the mesh (a file, or a builder with parameters), materials per
physical volume, interfaces, supports, loads (with time functions) and the
analysis with its options. Parsing checks every key and value and names the
offending one and the fix; what needs the mesh (surface names, reference
points) is checked by :func:`reference.model.build_model` before assembly.
See docs/case-files.md.
"""
from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field

from core.errors import InputError
from core.input_checks import known_keys as _known
from core.input_checks import set_dotted as _set_dotted
from reference.components import COMPONENTS, Support
from reference.materials import material
from reference.time_functions import TimeFunction

ANALYSES = ("linear_static", "prestressed", "buckling", "nonlinear_static", "transient")


@dataclass(frozen=True)
class MeshSpec:
    """The [mesh] table: a mesh file or a gmsh builder with its options.

    file: a .msh path (resolved against the case file's folder); builder: a name of the meshes
    registry, with ``params`` its dimensions (m). size (characteristic element size, m), hex
    (hexahedra), layers (element layers through extruded thicknesses) and refine (size factor near
    interface patches) are builder options, None: the builder's default; order: geometry order, 1 or 2.
    """

    file: str | None = None
    builder: str | None = None
    params: dict = field(default_factory=dict)
    size: float | None = None
    order: int = 2
    hex: bool | None = None
    layers: int | None = None
    refine: float | None = None


@dataclass(frozen=True)
class InterfaceSpec:
    """An interface: the mesh's physical surface ``surface`` and its reference point (m; None: the patch centroid)."""

    name: str
    surface: str
    point: tuple[float, float, float] | None = None

    def same_place(self, other: "InterfaceSpec | None") -> bool:
        """Whether ``other`` (of another file) is the same patch and reference point, whatever its name."""
        return other is not None and (self.surface, self.point) == (other.surface, other.point)


@dataclass(frozen=True)
class LoadSpec:
    """An interface load: force (N) and moment (N·m) at the reference point, times a time function."""

    interface: str
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    follower: bool = False
    time: TimeFunction = field(default_factory=TimeFunction.constant)

    @property
    def vector6(self) -> tuple[float, ...]:
        """(Fx, Fy, Fz, Mx, My, Mz): the force (N) and the moment (N·m) as one tuple."""
        return tuple(self.force) + tuple(self.moment)


@dataclass(frozen=True)
class PrescribedSpec:
    """A prescribed rigid motion of an interface patch (transient analyses; reference/prescribed_motion.py).

    The patch nodes follow X -> R(t)(X - center) + center + translation(t): R turns by angle(t) (rad)
    about ``axis`` (unit vector) through ``center`` (m; None: the interface's reference point);
    translation(t) has one time function per component (m). Both start at zero (t = 0 is the
    reference configuration).
    """

    interface: str
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    angle: TimeFunction = field(default_factory=lambda: TimeFunction("0"))
    center: tuple[float, float, float] | None = None
    translation: tuple[TimeFunction, TimeFunction, TimeFunction] = field(
        default_factory=lambda: (TimeFunction("0"),) * 3)


@dataclass(frozen=True)
class Case:
    """A parsed and validated case file (:func:`parse_case`).

    source: the file's path (it names the file in errors); degree: the displacement element degree
    (1 or 2); materials: {volume name: Material}; interfaces: {name: InterfaceSpec}; analysis: the
    [analysis] type, with ``options`` the type's sub-table overridden by the keys of [analysis]
    itself; raw: the TOML tree (overrides applied); prescribed: the [[prescribed]] motions.
    """

    source: str
    mesh: MeshSpec
    degree: int
    materials: dict
    interfaces: dict[str, InterfaceSpec]
    supports: tuple[Support, ...]
    loads: tuple[LoadSpec, ...]
    analysis: str
    options: dict
    raw: dict = field(repr=False, default_factory=dict)
    prescribed: tuple[PrescribedSpec, ...] = ()

    @property
    def acted_on(self) -> set[str]:
        """The interfaces the case's supports hold or its loads load."""
        return {s.interface for s in self.supports if s.on == "interface"} | {ld.interface for ld in self.loads}


def _where(src, key):
    return f"{src}: {key}"


def _vec3(src, key, value) -> tuple[float, float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) == 3):
        raise InputError(f"{_where(src, key)} = {value!r}: give three numbers, e.g. [0.0, 0.0, -1000.0]")
    out = []
    for v in value:
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise InputError(f"{_where(src, key)} = {value!r}: {v!r} is not a finite number")
        out.append(float(v))
    return tuple(out)


def load_case(path: str, overrides: dict | None = None) -> Case:
    """Read and validate a case file. ``overrides``: {dotted.key: value} (e.g. from --set)."""
    if not os.path.isfile(path):
        raise InputError(f"case file '{path}' does not exist")
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    for key, value in (overrides or {}).items():
        _set_dotted(raw, key, value)
    return parse_case(raw, source=path)


def parse_case(raw: dict, source: str = "case") -> Case:
    """Validate a TOML tree ``raw`` into a :class:`Case`; ``source`` names it in errors.

    Every key and value is checked (the error names the offending one and the fix); a relative mesh
    file is resolved against the folder of ``source``. What needs the mesh (surface names, reference
    points) is checked later, by :func:`reference.model.build_model`.
    """
    src = source
    _known(src, raw, ("title", "mesh", "materials", "element", "interfaces", "supports", "loads", "analysis",
                     "prescribed"),
           "the top level")
    m = raw.get("mesh")
    if not isinstance(m, dict):
        raise InputError(f"{src}: missing [mesh] table (give file = \"body.msh\" or builder = \"bar\")")
    _known(src, m, ("file", "builder", "params", "size", "order", "hex", "layers", "refine"), "[mesh]")
    if ("file" in m) == ("builder" in m):
        raise InputError(f"{src}: [mesh] needs exactly one of file = \"...msh\" or builder = \"NAME\"")
    mesh_file = m.get("file")
    if mesh_file is not None:
        mesh_file = os.path.join(os.path.dirname(os.path.abspath(src)), mesh_file) if not os.path.isabs(mesh_file) else mesh_file
        if not os.path.isfile(mesh_file):
            raise InputError(f"{src}: [mesh] file = '{m['file']}' does not exist (resolved: {mesh_file})")
    params = m.get("params", {})
    if not isinstance(params, dict):
        raise InputError(f"{src}: [mesh.params] must be a table of builder dimensions")
    mesh = MeshSpec(file=mesh_file, builder=m.get("builder"), params=dict(params), size=m.get("size"),
                    order=m.get("order", 2), hex=m.get("hex"), layers=m.get("layers"), refine=m.get("refine"))
    if mesh.builder is not None:
        from meshes import registry

        if mesh.builder not in registry.BUILDERS:
            raise InputError(f"{src}: [mesh] builder = '{mesh.builder}' is unknown (builders: {', '.join(registry.BUILDERS)})")
        registry.validate(mesh.builder, mesh.params)
        registry.mesh_options(mesh.builder, mesh, where=f"{src}: [mesh]")   # types too: size = "coarse", hex = "yes"

    element = raw.get("element", {})
    _known(src, element, ("degree",), "[element]")
    degree = element.get("degree", 2)
    if degree not in (1, 2):
        raise InputError(f"{src}: [element] degree = {degree!r} must be 1 or 2")

    mats = raw.get("materials", {})
    if not isinstance(mats, dict):
        raise InputError(f"{src}: [materials] must map volume names to materials, e.g. steel = \"E=210e9,nu=0.3,rho=7850\"")
    materials = {}
    for vol, spec in mats.items():
        if not isinstance(spec, (str, dict)):
            raise InputError(f"{src}: [materials] {vol} = {spec!r}: give a library name or explicit values, e.g. "
                             f"{vol} = \"steel\" or {vol} = \"E=210e9,nu=0.3,rho=7850\" (or a table "
                             f"{{E = 210e9, nu = 0.3, rho = 7850}})")
        try:
            materials[vol] = material(spec if isinstance(spec, str) else ",".join(f"{k}={v}" for k, v in spec.items()))
        except InputError as exc:
            raise InputError(f"{src}: [materials] {vol}: {exc}") from None

    interfaces = {}
    for name, spec in (raw.get("interfaces") or {}).items():
        if not isinstance(spec, dict):
            raise InputError(f"{src}: [interfaces.{name}] must be a table with surface = \"...\"")
        _known(src, spec, ("surface", "point"), f"[interfaces.{name}]")
        point = _vec3(src, f"interfaces.{name}.point", spec["point"]) if "point" in spec else None
        interfaces[name] = InterfaceSpec(name, spec.get("surface", name), point)

    supports = []
    for i, s in enumerate(raw.get("supports") or []):
        where = f"supports[{i}]"
        _known(src, s, ("interface", "surface", "curve", "point", "components", "kind"), where)
        given = [k for k in ("interface", "surface", "curve", "point") if k in s]
        if len(given) != 1:
            raise InputError(f"{src}: {where}: give exactly one of interface = NAME (an interface's patch), or surface, "
                             f"curve or point = NAME (a physical group of the mesh, held node by node); got "
                             f"{', '.join(given) or 'none'}")
        on = given[0]
        name = s[on]
        if not isinstance(name, str) or not name:
            raise InputError(f"{src}: {where} {on} = {name!r}: give the name as a string")
        if on == "interface" and name not in interfaces:
            raise InputError(f"{src}: {where} interface = {name!r} is not defined (interfaces: {', '.join(interfaces) or 'none'}); "
                             "add it under [interfaces]")
        kind = s.get("kind", "interface" if on == "interface" else "dirichlet")
        comps = s.get("components", list(COMPONENTS) if kind == "interface" else ["ux", "uy", "uz"])
        try:
            supports.append(Support(name, tuple(comps), kind, on))
        except InputError as exc:
            raise InputError(f"{src}: {where}: {exc}") from None

    loads = []
    for i, ld in enumerate(raw.get("loads") or []):
        where = f"loads[{i}]"
        _known(src, ld, ("interface", "force", "moment", "follower", "time"), where)
        name = ld.get("interface")
        if name not in interfaces:
            raise InputError(f"{src}: {where} interface = {name!r} is not defined (interfaces: {', '.join(interfaces) or 'none'}); "
                             "a load must act on an interface")
        try:
            tf = TimeFunction.parse(ld.get("time", "1"))
        except InputError as exc:
            raise InputError(f"{src}: {where} time: {exc}") from None
        loads.append(LoadSpec(name, _vec3(src, f"{where}.force", ld.get("force", [0, 0, 0])),
                              _vec3(src, f"{where}.moment", ld.get("moment", [0, 0, 0])),
                              bool(ld.get("follower", False)), tf))

    an = raw.get("analysis")
    if not isinstance(an, dict) or "type" not in an:
        raise InputError(f"{src}: missing [analysis] with type = one of {', '.join(ANALYSES)}")
    if an["type"] not in ANALYSES:
        raise InputError(f"{src}: [analysis] type = '{an['type']}' is unknown (types: {', '.join(ANALYSES)})")
    # Options: the sub-table named after the chosen type ([analysis.nonlinear_static]
    # steps = 10), so a case can carry options for several analyses and
    # `--set analysis.type=...` switches between them, then the keys of [analysis] itself.
    # Keys directly in [analysis] (and --set analysis.KEY=...) override the sub-table.
    options = dict(an.get(an["type"], {})) if isinstance(an.get(an["type"]), dict) else {}
    options.update({k: v for k, v in an.items() if k != "type" and not (k in ANALYSES and isinstance(v, dict))})
    if an["type"] == "linear_static" and options:
        # the other analyses check their options (reference/analyses/*): linear_static has none
        raise InputError(f"{src}: [analysis] {', '.join(sorted(options))}: linear_static takes no options "
                         f"(only type = \"linear_static\"); remove {'it' if len(options) == 1 else 'them'} or choose "
                         f"another type ({', '.join(ANALYSES)})")
    prescribed = _parse_prescribed(src, raw.get("prescribed") or [], interfaces, supports, an["type"])
    return Case(src, mesh, degree, materials, interfaces, tuple(supports), tuple(loads), an["type"], options, raw,
                prescribed)


def _parse_prescribed(src, tables, interfaces, supports, analysis) -> tuple[PrescribedSpec, ...]:
    """[[prescribed]] tables: interface, axis, angle, center, translation (see PrescribedSpec)."""
    if not isinstance(tables, list):
        raise InputError(f"{src}: prescribed must be an array of tables ([[prescribed]] interface = \"root\" ...)")
    if tables and analysis != "transient":
        raise InputError(f"{src}: [[prescribed]] motion needs [analysis] type = \"transient\" (type is "
                         f"'{analysis}'); remove the [[prescribed]] tables or change the analysis")
    out, seen = [], set()
    supported = {s.interface for s in supports}
    for i, p in enumerate(tables):
        where = f"prescribed[{i}]"
        if not isinstance(p, dict):
            raise InputError(f"{src}: {where} must be a table with interface = \"...\"")
        _known(src, p, ("interface", "axis", "angle", "center", "translation"), where)
        name = p.get("interface")
        if name not in interfaces:
            raise InputError(f"{src}: {where} interface = {name!r} is not defined (interfaces: "
                             f"{', '.join(interfaces) or 'none'}); add it under [interfaces]")
        if name in supported:
            raise InputError(f"{src}: {where} interface = '{name}' is also a support: a patch is either held "
                             "([[supports]]) or driven ([[prescribed]]); remove one")
        if name in seen:
            raise InputError(f"{src}: {where} interface = '{name}' is prescribed twice; combine the motions in one table")
        seen.add(name)
        if "angle" not in p and "translation" not in p:
            raise InputError(f"{src}: {where}: give angle = \"...\" (rad, a time function) with axis = [x, y, z], "
                             "and/or translation = [\"...\", \"...\", \"...\"] (m)")
        axis = _vec3(src, f"{where}.axis", p.get("axis", [0.0, 0.0, 1.0]))
        norm = math.sqrt(sum(a * a for a in axis))
        if not norm > 0.0:
            raise InputError(f"{src}: {where}.axis = {list(axis)}: the rotation axis must be a nonzero vector, "
                             "e.g. [0, 0, 1]")
        axis = tuple(a / norm for a in axis)
        try:
            angle = TimeFunction.parse(p.get("angle", "0"))
        except InputError as exc:
            raise InputError(f"{src}: {where}.angle: {exc}") from None
        center = _vec3(src, f"{where}.center", p["center"]) if "center" in p else None
        tr = p.get("translation", [0, 0, 0])
        if not (isinstance(tr, list) and len(tr) == 3):
            raise InputError(f"{src}: {where}.translation = {tr!r}: give three time functions or numbers (m), "
                             "e.g. [\"0\", \"0\", \"0.01*sin(2*pi*t)\"]")
        try:
            translation = tuple(TimeFunction.parse(c) for c in tr)
        except InputError as exc:
            raise InputError(f"{src}: {where}.translation: {exc}") from None
        start = [angle(0.0)] + [c(0.0) for c in translation]
        if any(v != 0.0 for v in start):
            raise InputError(f"{src}: {where}: the motion must start at the reference configuration (angle(0) = "
                             f"{start[0]!r}, translation(0) = {start[1:]!r}); shift the time functions so they "
                             "are 0 at t = 0")
        out.append(PrescribedSpec(name, axis, angle, center, translation))
    return tuple(out)
