"""Body files (TOML): how one flexible body is reduced to a modal data file (`nomo reduce`).

A body file names the mesh, element degree, materials and interfaces exactly
as a case file does (reference/case.py parses those tables, with the same
checks and messages), and adds what the reduction needs:

* per interface, which loads its joint carries: ``carries = "forces"`` (a
  ball joint, a bushing: Fx, Fy, Fz) or ``"forces+moments"`` (default: all six);
  these are the unit loads of the frequency-response modes and of the unit
  geometric stiffness matrices;
* ``[frame]``: ``type = "buckens"`` (free-free eigenmodes, mean axes; default),
  ``"clamped"`` with ``interface = NAME`` (modes with that interface's
  rigid fit held, Bᵀφ = 0), or ``"supported"`` (modes of the body held by its
  ``[[supports]]``);
* ``[[supports]]`` (only with ``type = "supported"``): the same tables as a case
  file's (``interface = NAME`` on a rigid fit, or ``surface | curve | point =
  NAME`` on a physical group, node by node, with ``components``), held in the
  FE model the modes are computed on, as SIMPACK's FEMBS or a Craig–Bampton
  reduction holds the boundary DOFs: the reduced body is then meant to be
  attached to ground or a joint there; they must hold the body (no mechanism);
* ``[modes]``: the recipe — either explicit (``eigen = N``, ``frm =
  "all-interfaces" | "none" | [names]``, ``omega0 = "half-first" | Hz``,
  ``omega_max_hz``) or the paper's model F (``recipe = "F"``, ``omega_a_hz``);
* ``[options]``: ``mode_shapes``, ``stress_modes``, ``geometric_stiffness``,
  ``damping = {type = "rayleigh", alpha, beta} | {type = "modal", ratio}``,
  ``second_order`` (model C: quadratic and cubic SVK stiffness tensors of the modes);
  ``[modes] modal_derivatives = N`` adds the static modal derivatives of the first N eigenmodes.

Everything is checked here, before any mesh or matrix exists; what needs the
mesh (surface names) is checked by the pipeline before assembly. See
docs/body-files.md.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from core.errors import InputError
from core.input_checks import boolean as _bool
from core.input_checks import known_keys as _known
from core.input_checks import number as _number
from core.input_checks import read_toml
from core.input_checks import set_dotted as _set_dotted
from reference.case import Case, parse_case

FRAMES = ("buckens", "clamped", "supported")
CARRIES = ("forces", "forces+moments")
RECIPES = ("F",)
DAMPING_TYPES = ("none", "rayleigh", "modal")
TOP_KEYS = ("title", "mesh", "element", "materials", "interfaces", "supports", "frame", "modes", "options")
MODES_KEYS = ("eigen", "frm", "omega0", "omega_max_hz", "recipe", "omega_a_hz", "min_contribution",
              "modal_derivatives", "select")
SELECT_KEYS = ("by", "count", "threshold", "cases", "loads", "points")
#: modes.select.loads = "measured": the interface loads a study measures in its reference run (a scene study's
#: [reference] loads_at); the study puts them in before the body file is read (scenes/study/measured_loads.py)
MEASURED = "measured"
SELECT_BY = ("participation",)
OPTIONS_KEYS = ("mode_shapes", "stress_modes", "geometric_stiffness", "damping", "second_order")


@dataclass(frozen=True)
class SelectionSpec:
    """Model E: the eigenmodes kept by their participation factors for load cases (reduction.selection).

    count:     keep the ``count`` elastic eigenmodes with the largest factors (the paper's "15 em-pf"), or
    threshold: keep those whose factor is at least this share (0.01: 1 %); exactly one of the two is set
    cases:     case files (absolute paths) whose supports and loads give the load states: each state is
               the static deformation of the body, so supported, under the case's loads as written (a
               transient case's time functions are not applied: its load amplitudes)
    points:    interfaces whose motions (translations and rotations, each in its own unit) count
    load_sets: instead of cases: interface loads (reduction.interface_loads_file.LoadSet), each state the
               static deformation of the body in its own frame under them (free: inertia relief; clamped:
               the frame interface held; supported: its supports)
    loads_file: the file the load sets came from (absolute path; None: given inline)
    """

    count: int | None
    threshold: float | None
    cases: tuple[str, ...]
    points: tuple[str, ...]
    load_sets: tuple = ()
    loads_file: str | None = None


@dataclass(frozen=True)
class RecipeSpec:
    """Which modes to compute.

    recipe:       None (explicit) or "F" (the paper's model F: frm at every carried unit load at ω₀,
                  eigenmodes up to 2 ω_a, orthogonalise, deselect)
    eigen:        number of eigenmodes (explicit recipe)
    frm:          interfaces whose carried unit loads get a frequency-response mode (empty: none)
    omega0:       "half-first" (ω₀ = ω₁/2, the paper's step 2) or ω₀/2π in Hz (0: static modes)
    omega_max_hz: deselect frm whose re-diagonalised frequency ω̄/2π exceeds this (None: keep all)
    omega_a_hz:   upper frequency of interest ω_a/2π (recipe F)
    min_contribution: recipe F: also drop frm whose modal contribution at ω_a is below this
                  (reduction.deselection; 0.03 ≈ ω̄ > 6 ω_a)
    modal_derivatives: explicit recipe: add the static modal derivatives θ_ij (i <= j) of the first
                  N eigenmodes to the set (model C, reduction.modal_derivatives; 0: none)
    select:       explicit recipe: keep only the eigenmodes that the participation factors select
                  (model E, :class:`SelectionSpec`), before any frm join them; None: keep all
    """

    recipe: str | None = None
    eigen: int = 0
    frm: tuple[str, ...] = ()
    omega0: str | float = "half-first"
    omega_max_hz: float | None = None
    omega_a_hz: float | None = None
    min_contribution: float | None = None
    modal_derivatives: int = 0
    select: SelectionSpec | None = None


@dataclass(frozen=True)
class DampingSpec:
    """Structural damping of the reduced model: D = α M + β K (rayleigh) or ζ per mode (modal)."""

    type: str = "none"
    alpha: float = 0.0      # 1/s
    beta: float = 0.0       # s
    ratio: float = 0.0      # ζ, dimensionless


@dataclass(frozen=True)
class BodyFile:
    """A validated body file: the reference case, what each interface carries, the frame, recipe, damping and outputs.

    carries: {interface: "forces" | "forces+moments"}; text: the file as written (provenance).
    """

    source: str
    title: str
    case: Case                       # mesh, degree, materials, interfaces, the [[supports]] (no loads)
    carries: dict                    # interface name -> "forces" | "forces+moments"
    frame: str = "buckens"
    frame_interface: str | None = None
    recipe: RecipeSpec = field(default_factory=RecipeSpec)
    mode_shapes: bool = False
    stress_modes: bool = False
    geometric_stiffness: bool = False
    damping: DampingSpec = field(default_factory=DampingSpec)
    text: str = field(default="", repr=False)   # the file as written (provenance)
    second_order: bool = False       # model C: the quadratic and cubic SVK stiffness of the final modes

    def unit_loads(self, names=None) -> list[tuple[str, int]]:
        """(interface, component index 0..5 = Fx..Mz) of every carried unit load, in file order."""
        names = list(self.carries) if names is None else list(names)
        return [(n, k) for n in names for k in range(3 if self.carries[n] == "forces" else 6)]


def load_body_file(path: str, overrides: dict | None = None) -> BodyFile:
    """Read and validate a body file. ``overrides``: {dotted.key: value} (from --set)."""
    raw, text = read_toml(path, "body file")
    for key, value in (overrides or {}).items():
        _set_dotted(raw, key, value)
    return parse_body_file(raw, source=path, text=text)


def parse_body_file(raw: dict, source: str = "body", text: str = "") -> BodyFile:
    """Validate the parsed TOML tables ``raw`` of a body file and build its BodyFile (``source`` names it in errors)."""
    src = source
    _known(src, raw, TOP_KEYS, "the top level")
    if not raw.get("interfaces"):
        raise InputError(f"{src}: no [interfaces.NAME] tables: a reduced body needs at least one interface "
                         "(where joints and force elements attach), e.g. [interfaces.root] surface = \"end0\"")
    carries, ifaces = {}, {}
    for name, spec in raw["interfaces"].items():
        if not isinstance(spec, dict):
            raise InputError(f"{src}: [interfaces.{name}] must be a table with surface = \"...\"")
        c = spec.get("carries", "forces+moments")
        if c not in CARRIES:
            raise InputError(f"{src}: interfaces.{name}.carries = {c!r}: must be \"forces\" (a ball joint or bushing: "
                             "Fx, Fy, Fz) or \"forces+moments\" (a clamp or hinge: all six)")
        carries[name] = c
        ifaces[name] = {k: v for k, v in spec.items() if k != "carries"}
    case_raw = {k: raw[k] for k in ("title", "mesh", "element", "materials") if k in raw}
    case_raw["interfaces"] = ifaces
    case_raw["analysis"] = {"type": "linear_static"}  # placeholder: a body file runs no nodal analysis
    if "supports" in raw:
        if not isinstance(raw["supports"], list) or not raw["supports"]:
            raise InputError(f"{src}: supports = {raw['supports']!r}: give [[supports]] tables, e.g. [[supports]] "
                             "curve = \"edges\", components = [\"uy\"]")
        case_raw["supports"] = raw["supports"]
    case = parse_case(case_raw, source=src)

    frame_t = raw.get("frame", {})
    _known(src, frame_t, ("type", "interface"), "[frame]")
    frame = frame_t.get("type", "buckens")
    if frame not in FRAMES:
        raise InputError(f"{src}: [frame] type = {frame!r}: must be \"buckens\" (free-free, mean axes), "
                         "\"clamped\" (with interface = NAME) or \"supported\" (held by the [[supports]])")
    frame_iface = frame_t.get("interface")
    if frame == "clamped":
        if frame_iface not in carries:
            raise InputError(f"{src}: [frame] type = \"clamped\" needs interface = one of {', '.join(carries)} "
                             f"(got {frame_iface!r})")
    elif frame_iface is not None:
        raise InputError(f"{src}: [frame] interface = {frame_iface!r} is only used with type = \"clamped\"; "
                         "remove it or set type = \"clamped\"")
    _check_frame_supports(src, frame, frame_iface, case.supports)

    recipe = _parse_recipe(src, raw.get("modes"), carries, frame_iface, case.interfaces)

    opts = raw.get("options", {})
    _known(src, opts, OPTIONS_KEYS, "[options]")
    mode_shapes = _bool(src, "options.mode_shapes", opts.get("mode_shapes", False))
    stress_modes = _bool(src, "options.stress_modes", opts.get("stress_modes", False))
    kgeo = _bool(src, "options.geometric_stiffness", opts.get("geometric_stiffness", False))
    damping = _parse_damping(src, opts.get("damping", {"type": "none"}))
    second_order = _bool(src, "options.second_order", opts.get("second_order", False))
    return BodyFile(src, str(raw.get("title", os.path.splitext(os.path.basename(src))[0])), case, carries,
                    frame, frame_iface, recipe, mode_shapes, stress_modes, kgeo, damping, text,
                    second_order=second_order)


def _check_frame_supports(src, frame, frame_iface, supports) -> None:
    """Supports belong to the "supported" frame only, which needs them: the other frames are other bodies."""
    if frame == "supported" and not supports:
        raise InputError(f"{src}: [frame] type = \"supported\" computes the modes of the body held by its [[supports]], "
                         "but the file has none: add e.g. [[supports]] curve = \"edges\", components = [\"uy\"] (or "
                         "use type = \"buckens\" for the free body)")
    if not supports or frame == "supported":
        return
    if frame == "buckens":
        raise InputError(f"{src}: [[supports]] with the Buckens frame: its modes are those of the free body (mean axes, "
                         "the six rigid-body motions left to the multibody frame), which supports contradict; set "
                         "[frame] type = \"supported\" (the modes of the body so held, for a body attached to ground "
                         "or a joint there) or remove the [[supports]]")
    raise InputError(f"{src}: [[supports]] with [frame] type = \"clamped\": the clamped frame holds interface "
                     f"'{frame_iface}' alone; for more supports set type = \"supported\", drop interface and add "
                     f"[[supports]] interface = \"{frame_iface}\" (all six components: the same clamp)")


def _parse_recipe(src, t, carries, frame_iface, interfaces) -> RecipeSpec:
    if t is None:
        raise InputError(f"{src}: missing [modes] table: give eigen = N (and frm = \"all-interfaces\"), "
                         "or recipe = \"F\" with omega_a_hz = ...")
    _known(src, t, MODES_KEYS, "[modes]")
    recipe = t.get("recipe")
    if recipe is not None and recipe not in RECIPES:
        raise InputError(f"{src}: modes.recipe = {recipe!r}: the known recipe is \"F\" (the paper's model F); "
                         "or leave it out and give eigen = N, frm = ...")
    frm_v = t.get("frm", "all-interfaces" if recipe == "F" else "none")
    if frm_v == "all-interfaces":
        frm = tuple(n for n in carries if n != frame_iface)
    elif frm_v == "none":
        frm = ()
    elif isinstance(frm_v, list) and all(isinstance(n, str) for n in frm_v):
        for n in frm_v:
            if n not in carries:
                raise InputError(f"{src}: modes.frm names interface '{n}', which is not defined "
                                 f"(interfaces: {', '.join(carries)})")
        if len(set(frm_v)) != len(frm_v):
            raise InputError(f"{src}: modes.frm = {frm_v}: an interface is named twice")
        frm = tuple(frm_v)
    else:
        raise InputError(f"{src}: modes.frm = {frm_v!r}: give \"all-interfaces\", \"none\" or a list of interface "
                         f"names (interfaces: {', '.join(carries)})")
    if frame_iface is not None and frame_iface in frm:
        raise InputError(f"{src}: modes.frm includes '{frame_iface}', the clamped frame interface: its loads are "
                         "reactions of the frame and give no deformation; remove it from frm")
    omega0 = t.get("omega0", "half-first")
    if omega0 != "half-first":
        omega0 = _number(src, "modes.omega0", omega0, nonnegative=True) if not isinstance(omega0, str) else None
        if omega0 is None:
            raise InputError(f"{src}: modes.omega0 = {t['omega0']!r}: give \"half-first\" (ω₀ = ω₁/2) or a "
                             "frequency in Hz (0: static modes)")
    omax = t.get("omega_max_hz")
    omax = None if omax is None else _number(src, "modes.omega_max_hz", omax, positive=True)
    if recipe == "F":
        if "select" in t:
            raise InputError(f"{src}: modes.select with recipe = \"F\": the recipe selects its own modes (by "
                             "frequency and contribution); drop recipe and give eigen = N, select = {...}")
        if "modal_derivatives" in t:
            raise InputError(f"{src}: modes.modal_derivatives with recipe = \"F\": the recipe selects its own modes; "
                             "drop recipe and give eigen = N, modal_derivatives = k (k <= N)")
        if "eigen" in t:
            raise InputError(f"{src}: modes.eigen with recipe = \"F\": the recipe takes every eigenmode up to "
                             "2·omega_a_hz; remove eigen (or drop recipe and give eigen = N)")
        if "omega_a_hz" not in t:
            raise InputError(f"{src}: recipe = \"F\" needs omega_a_hz, the upper frequency of interest in Hz "
                             "(e.g. omega_a_hz = 40)")
        oa = _number(src, "modes.omega_a_hz", t["omega_a_hz"], positive=True)
        if not frm:
            raise InputError(f"{src}: recipe = \"F\" builds frequency-response modes for the interface loads; "
                             "frm = \"none\" leaves none (give interfaces or drop recipe)")
        mc = t.get("min_contribution")
        mc = None if mc is None else _number(src, "modes.min_contribution", mc, positive=True)
        if omax is not None and not omax > 2 * oa:
            raise InputError(f"{src}: modes.omega_max_hz = {omax} is not above 2·omega_a_hz = {2 * oa}: it would drop "
                             "frequency-response modes inside the eigenmode range; the paper takes 6·omega_a_hz")
        return RecipeSpec("F", 0, frm, omega0, omax, oa, mc)
    for key in ("omega_a_hz", "min_contribution"):
        if key in t:
            raise InputError(f"{src}: modes.{key} belongs to recipe = \"F\"; add recipe = \"F\" or remove it")
    eigen = t.get("eigen", 0)
    if isinstance(eigen, bool) or not isinstance(eigen, int) or eigen < 0:
        raise InputError(f"{src}: modes.eigen = {eigen!r}: must be a whole number of eigenmodes >= 0 (e.g. 8)")
    if eigen == 0 and not frm:
        raise InputError(f"{src}: [modes] asks for no modes: give eigen = N and/or frm = \"all-interfaces\"")
    if eigen == 0 and omega0 == "half-first":
        raise InputError(f"{src}: modes.omega0 = \"half-first\" needs the first eigenfrequency: give eigen >= 1 "
                         "or omega0 in Hz")
    md = t.get("modal_derivatives", 0)
    if isinstance(md, bool) or not isinstance(md, int) or not 0 <= md <= eigen:
        raise InputError(f"{src}: modes.modal_derivatives = {md!r}: must be a whole number from 0 to modes.eigen = "
                         f"{eigen} (the derivatives θ_ij of the first N eigenmodes; N(N+1)/2 shapes)")
    select = None
    if "select" in t:
        if md:
            raise InputError(f"{src}: modes.select with modal_derivatives: the derivatives are of the first N "
                             "eigenmodes, which a selection may drop; give one or the other")
        select = _parse_select(src, t["select"], eigen, carries, interfaces)
    return RecipeSpec(None, eigen, frm, omega0, omax, None, modal_derivatives=md, select=select)


def _parse_select(src, t, eigen, carries, interfaces) -> SelectionSpec:
    """modes.select = {by = "participation", count = N | threshold = x, cases = [...] | loads = ..., points = [...]}."""
    where = "modes.select"
    if not isinstance(t, dict):
        raise InputError(f"{src}: {where} = {t!r}: give a table, e.g. select = {{by = \"participation\", count = 15, "
                         "cases = [\"lc2.toml\"], points = [\"p20\"]}}")
    _known(src, t, SELECT_KEYS, where)
    by = t.get("by", "participation")
    if by not in SELECT_BY:
        raise InputError(f"{src}: {where}.by = {by!r}: the known selection is \"participation\" (model E)")
    if eigen < 1:
        raise InputError(f"{src}: {where} selects among the eigenmodes, but modes.eigen = {eigen}: give the number "
                         "of candidate eigenmodes (e.g. eigen = 30)")
    if ("count" in t) == ("threshold" in t):
        raise InputError(f"{src}: {where}: give either count = N (the N largest factors) or threshold = x (factors "
                         "of at least x, e.g. 0.01), not both or neither")
    count = threshold = None
    if "count" in t:
        count = t["count"]
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= eigen:
            raise InputError(f"{src}: {where}.count = {count!r}: must be a whole number from 1 to modes.eigen = "
                             f"{eigen} (the candidates)")
    else:
        threshold = _number(src, f"{where}.threshold", t["threshold"], positive=True)
        if not threshold < 1:
            raise InputError(f"{src}: {where}.threshold = {threshold!r}: a factor is a share, below 1 (e.g. 0.01)")
    if ("cases" in t) == ("loads" in t):
        raise InputError(f"{src}: {where}: give either cases = [\"CASE.toml\", ...] (the static deformation under "
                         "each case's supports and loads) or loads = [...] | \"LOADS.toml\" (interface loads, the "
                         "body in its own frame), not both or neither")
    paths, load_sets, loads_file = [], (), None
    if "loads" in t:
        from reduction.interface_loads_file import parse_load_sets

        if t["loads"] == MEASURED:
            raise InputError(f"{src}: {where}.loads = \"{MEASURED}\" takes the interface loads a study measures in "
                             "its reference run: name the mode set in a scene study variant's set, with "
                             "[reference] loads_at = [times] (docs/studies.md); elsewhere give the loads inline or "
                             "as a loads file")
        load_sets, loads_file = parse_load_sets(src, f"{where}.loads", t["loads"], carries,
                                                os.path.dirname(os.path.abspath(src)))
    else:
        paths = _selection_cases(src, where, t["cases"], interfaces)
    points = t.get("points")
    if not isinstance(points, list) or not points or not all(isinstance(p, str) for p in points):
        raise InputError(f"{src}: {where}.points = {points!r}: give the interfaces whose motion counts, e.g. "
                         f"points = [\"{next(iter(carries))}\"]")
    for p in points:
        if p not in carries:
            raise InputError(f"{src}: {where}.points names '{p}', which is not an interface here "
                             f"(interfaces: {', '.join(carries)})")
    if len(set(points)) != len(points):
        raise InputError(f"{src}: {where}.points = {points}: an interface is named twice")
    return SelectionSpec(count, threshold, tuple(paths), tuple(points), load_sets, loads_file)


def _selection_cases(src, where, cases, interfaces) -> list[str]:
    """The absolute paths of modes.select.cases, each a case with supports and loads on this body's interfaces."""
    from reference.case import load_case

    if not isinstance(cases, list) or not cases or not all(isinstance(c, str) for c in cases):
        raise InputError(f"{src}: {where}.cases = {cases!r}: give a list of case files (relative to this file) "
                         "whose supports and loads are the load states, e.g. cases = [\"../reference/lc2.toml\"]")
    base = os.path.dirname(os.path.abspath(src))
    paths = []
    for c in cases:
        path = os.path.normpath(os.path.join(base, c))
        try:
            case = load_case(path)
        except InputError as exc:
            raise InputError(f"{src}: {where}.cases names '{c}': {exc}") from None
        if not case.supports:
            raise InputError(f"{src}: {where}.cases names '{c}', which has no [[supports]]: a load state is the "
                             "static deformation of the supported body; give a case with supports")
        if not case.loads:
            raise InputError(f"{src}: {where}.cases names '{c}', which has no [[loads]]: it gives no load state")
        for name in sorted(case.acted_on):
            mine, theirs = interfaces.get(name), case.interfaces[name]
            if not theirs.same_place(mine):
                have = "is not defined here" if mine is None else (f"is surface '{mine.surface}', point "
                                                                   f"{mine.point} here")
                raise InputError(f"{src}: {where}.cases: '{c}' supports or loads interface '{name}' (surface "
                                 f"'{theirs.surface}', point {theirs.point}), which {have}; the case's supports and "
                                 "loads are applied to this body's interfaces by name: define it alike")
        paths.append(path)
    return paths


def _parse_damping(src, d) -> DampingSpec:
    _known(src, d, ("type", "alpha", "beta", "ratio"), "options.damping")
    kind = d.get("type", "none")
    if kind not in DAMPING_TYPES:
        raise InputError(f"{src}: options.damping.type = {kind!r}: must be one of {', '.join(DAMPING_TYPES)}")
    if kind == "rayleigh":
        if "ratio" in d or not ("alpha" in d or "beta" in d):
            raise InputError(f"{src}: options.damping: type = \"rayleigh\" takes alpha (1/s) and/or beta (s), "
                             "D = alpha·M + beta·K (e.g. {type = \"rayleigh\", beta = 1e-4})")
        return DampingSpec("rayleigh", _number(src, "options.damping.alpha", d.get("alpha", 0.0), nonnegative=True),
                           _number(src, "options.damping.beta", d.get("beta", 0.0), nonnegative=True))
    if kind == "modal":
        if "alpha" in d or "beta" in d or "ratio" not in d:
            raise InputError(f"{src}: options.damping: type = \"modal\" takes ratio = ζ, the damping ratio of "
                             "every mode (e.g. {type = \"modal\", ratio = 0.01})")
        zeta = _number(src, "options.damping.ratio", d["ratio"], nonnegative=True)
        if zeta >= 1.0:
            raise InputError(f"{src}: options.damping.ratio = {zeta}: must be below 1 (critical damping)")
        return DampingSpec("modal", ratio=zeta)
    if len(d) > (1 if "type" in d else 0):
        raise InputError(f"{src}: options.damping: type = \"none\" takes no other keys ({', '.join(d)})")
    return DampingSpec()
