"""The builders by name, parameter validation, and atomic .msh writing.

``BUILDERS`` maps a builder's name to a :class:`BuilderSpec` that imports
its module only when used, so one unfinished builder module never breaks
the others. The command line uses this module as::

    params = parse_sets(["length=2.5", "width=0.05"])   # --set key=value ...
    report = write_mesh("bar", MeshOptions(size=0.05), params, "bar.msh")

Parameters are validated (known name, right type) before any gmsh work.
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import gmsh

from core.errors import InputError
from core.files import atomic_file
from meshes.checks import MeshReport, check_model
from meshes.options import MeshOptions

MSH_FORMAT = 4.1  # read by gmsh 4.8 and 4.13, and by DOLFINx through gmsh


@dataclass(frozen=True)
class BuilderSpec:
    """Where a builder lives: ``module.function``; INTERFACES and DEFAULTS are read from the module.

    A module holding several builders (meshes.primitives) keys its DEFAULTS
    (and optionally INTERFACES) by builder name.
    """

    name: str
    module: str
    function: str

    def _module(self) -> ModuleType:
        try:
            return importlib.import_module(self.module)
        except ImportError as exc:
            raise InputError(
                f"mesh builder '{self.name}' is not available: module {self.module} could not be imported "
                f"({exc}); choose another builder ({', '.join(BUILDERS)})"
            ) from exc

    def _attribute(self, attr: str):
        module = self._module()
        if not hasattr(module, attr):
            raise InputError(f"mesh builder '{self.name}': module {self.module} defines no `{attr}`")
        value = getattr(module, attr)
        if isinstance(value, dict) and self.name in value and isinstance(value[self.name], (dict, tuple)):
            return value[self.name]
        return value

    @property
    def builder(self):
        """The builder function ``module.function`` (importing the module)."""
        return self._attribute(self.function)

    @property
    def interfaces(self) -> tuple[str, ...]:
        """The interface patches the builder tags: the module's ``INTERFACES`` (this builder's entry if keyed)."""
        return tuple(self._attribute("INTERFACES"))

    @property
    def defaults(self) -> dict:
        """A copy of the builder's default parameters: the module's ``DEFAULTS`` (this builder's entry if keyed)."""
        return dict(self._attribute("DEFAULTS"))

    @property
    def options(self) -> MeshOptions:
        """The module's ``DEFAULT_OPTIONS`` (a MeshOptions) if it defines one, else MeshOptions()."""
        module = self._module()
        value = getattr(module, "DEFAULT_OPTIONS", None)
        if isinstance(value, dict):
            value = value.get(self.name)
        return value if isinstance(value, MeshOptions) else MeshOptions()


BUILDERS: dict[str, BuilderSpec] = {
    spec.name: spec
    for spec in (
        BuilderSpec("bar", "meshes.primitives", "build_bar"),
        BuilderSpec("plate", "meshes.primitives", "build_plate"),
        BuilderSpec("panel", "meshes.panel", "build_panel"),
        BuilderSpec("yoke", "meshes.yoke", "build_yoke"),
        BuilderSpec("antiroll_bar", "meshes.antiroll_bar", "build_antiroll_bar"),
    )
}


def parse_sets(items) -> dict:
    """``["length=2.5", "material=aluminium"]`` -> ``{"length": 2.5, "material": "aluminium"}``.

    Values that read as numbers become floats (they must be finite), all
    others stay strings.
    """
    out: dict = {}
    for item in items or ():
        key, sep, text = str(item).partition("=")
        key, text = key.strip(), text.strip()
        if not sep or not key or not text:
            raise InputError(f"--set '{item}': expected key=value with a dimension name and a value (e.g. length=2.5)")
        if key in out:
            raise InputError(f"--set '{item}': `{key}` is given twice; give each dimension once")
        try:
            value = float(text)
        except ValueError:
            out[key] = text
            continue
        if not math.isfinite(value):
            raise InputError(f"--set '{item}': {text!r} is not a finite number (e.g. {key}=0.05)")
        out[key] = value
    return out


def spec(name: str) -> BuilderSpec:
    """The builder called ``name``; InputError listing the names otherwise."""
    try:
        return BUILDERS[name]
    except (KeyError, TypeError):
        raise InputError(f"mesh builder '{name}' is unknown; choose one of: {', '.join(BUILDERS)}") from None


def default_options(name: str) -> MeshOptions:
    """The mesh options builder ``name`` is meant to be used with by default."""
    return spec(name).options


#: the MeshOptions fields a mesh specification may set (None: the builder's default)
OPTION_FIELDS = ("size", "order", "hex", "layers", "refine")


def mesh_options(name: str, given=None, where: str | None = None) -> MeshOptions:
    """The mesh options of builder ``name``: its defaults with what ``given`` sets.

    ``given`` is any source with the attributes of OPTION_FIELDS (a value of None keeps the builder's
    default): the command line's arguments (``nomo mesh --size ...``), the MeshSpec of a case or body
    file's ``[mesh]`` table. ``where``: put before the message of an invalid option (e.g.
    ``"body.toml: [mesh]"``).
    """
    opts = default_options(name)
    changes = {k: getattr(given, k, None) for k in OPTION_FIELDS}
    try:
        return opts.with_(**{k: v for k, v in changes.items() if v is not None})
    except InputError as exc:
        if where is None:
            raise
        raise InputError(f"{where}: {exc}") from None


def mesh_hash(spec, where: str | None = None) -> tuple[str, str]:
    """(sha256 hex, what was hashed) of a mesh specification: the one key of a mesh (the plan, the modal data).

    ``spec`` has ``file`` (a .msh path: its bytes are hashed) or ``builder`` and ``params`` with the
    attributes of OPTION_FIELDS (a case or body file's MeshSpec): the builder's name, its validated
    parameters and the resolved mesh options (mesh_options) are hashed. ``where`` as in mesh_options.
    """
    if spec.file:
        with open(spec.file, "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest(), f"file {spec.file}"
    opts = mesh_options(spec.builder, spec, where)
    key = json.dumps({"builder": spec.builder, "params": validate(spec.builder, spec.params),
                      "options": dataclasses.asdict(opts)}, sort_keys=True)
    return hashlib.sha256(key.encode()).hexdigest(), f"builder {key}"


def describe(name: str) -> str:
    """A few lines for ``nomo mesh NAME --help-params``: summary, dimensions, interface patches."""
    builder = spec(name)
    doc = (builder.builder.__doc__ or "").strip().splitlines()
    lines = [f"{name}: {doc[0] if doc else builder.function}", "dimensions (--set KEY=VALUE, SI units):"]
    lines += [f"  {k} = {v!r}" for k, v in builder.defaults.items()]
    lines.append("interface patches (physical surfaces): " + ", ".join(builder.interfaces))
    opts = builder.options
    lines.append(f"default mesh: {'hexahedra' if opts.hex else 'tetrahedra'}, order {opts.order}, "
                 f"size {'builder default' if opts.size is None else opts.size}")
    return "\n".join(lines)


def validate(name: str, params: dict | None) -> dict:
    """Check ``params`` against the builder's DEFAULTS (names and types); return them converted.

    A number is accepted where the default is a number (converted to int
    where the default is an int and the value is whole), a string where
    it is a string. Values themselves (positive lengths...) are the
    builder's to check.
    """
    builder = spec(name)
    defaults = builder.defaults
    out = {}
    for key, value in (params or {}).items():
        if key not in defaults:
            raise InputError(
                f"mesh builder '{name}' has no dimension `{key}`; its dimensions are: "
                + ", ".join(f"{k} (default {v!r})" for k, v in defaults.items())
            )
        out[key] = _convert(name, key, value, defaults[key])
    return out


def build(name: str, options: MeshOptions = MeshOptions(), params: dict | None = None) -> gmsh.model:
    """Validate, then run builder ``name`` with ``params``; call inside ``gmsh_session()``."""
    if not isinstance(options, MeshOptions):
        raise InputError(f"`options` = {options!r}: must be a meshes.MeshOptions")
    checked = validate(name, params)
    return spec(name).builder(options, **checked)


def write_mesh(name: str, options: MeshOptions, params: dict | None, path: str | os.PathLike) -> MeshReport:
    """Build, check (the builder's INTERFACES and material volume required) and write ``path`` (.msh 4.1) atomically.

    The mesh is written to a temporary file in the same folder and renamed
    over ``path`` only when everything succeeded: on any error no new file
    is left (and an existing ``path`` is untouched).
    """
    from meshes.session import gmsh_session

    path = Path(path)
    if path.suffix != ".msh":
        raise InputError(f"mesh output '{path}': the file name must end in .msh (e.g. {path.with_suffix('.msh')})")
    if not path.parent.is_dir():
        raise InputError(f"mesh output '{path}': folder '{path.parent}' does not exist; create it first")
    builder = spec(name)
    checked = validate(name, params)
    interfaces = builder.interfaces
    defaults = builder.defaults
    # A builder with a `material` dimension names its (single) physical volume after it.
    volumes = [checked.get("material", defaults["material"])] if "material" in defaults else []
    with atomic_file(path, prefix=f".{path.stem}.") as tmp:
        with gmsh_session():
            builder.builder(options, **checked)
            report = check_model(required_volumes=volumes, required_surfaces=interfaces)
            gmsh.option.setNumber("Mesh.MshFileVersion", MSH_FORMAT)
            gmsh.option.setNumber("Mesh.SaveAll", 0)  # only the physical groups (checked: they hold every cell)
            gmsh.write(tmp)
    return report


def _convert(name: str, key: str, value, default):
    where = f"mesh builder '{name}': `{key}` = {value!r}"
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise InputError(f"{where}: must be true or false")
    if isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where}: must be a number (default {default!r}), e.g. {key}={default!r}")
        if not math.isfinite(value):
            raise InputError(f"{where}: must be a finite number (default {default!r})")
        if isinstance(default, int):
            if value != int(value):
                raise InputError(f"{where}: must be a whole number (default {default!r})")
            return int(value)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise InputError(f"{where}: must be a name (default {default!r}), e.g. {key}={default}")
        return value
    return value
