"""Study files (TOML): one reference, many model variants, the outputs they are compared on.

    title = "anti-roll bar, static load cases"
    [reference]
    cases = ["../reference/antiroll_bar_lc3.toml"]   # nomo reference case files (relative to this file);
                                                     # each case's own [analysis] is the reference model
    [outputs]
    points = ["p20"]                                 # interface motions compared (ux uy uz rx ry rz)
    [variants.A]
    kind = "nodal"
    analysis = "linear_static"                       # the case with this [analysis] type
    [variants."15 em-pf"]
    kind = "modal"
    body = "../bodies/antiroll_bar.toml"             # a body file (relative to this file)
    modes = { eigen = 30, select = { count = 15, cases = ["../reference/antiroll_bar_lc2.toml"], points = ["p20"] } }
    set = { "mesh.size" = 0.004 }                    # optional body-file overrides

A static study compares the interface motions of each case's static solution: nodal variants
re-run the case with another analysis type; modal variants reduce the body once and solve each
case on the reduced body (multibody.statics.modal_static). Everything is checked here, before any
work, with errors that name the file, the key, the value and the fix; parsing needs neither PETSc
nor DOLFINx. docs/studies.md documents the schema.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from core.errors import InputError
from core.input_checks import known_keys, read_toml

__all__ = ["NODAL_ANALYSES", "Study", "Variant", "load_study", "parse_study"]

TOP_KEYS = ("title", "reference", "outputs", "variants")
NODAL_ANALYSES = ("linear_static", "prestressed", "nonlinear_static")
KINDS = ("nodal", "modal")
NODAL_KEYS = ("kind", "analysis", "set")
MODAL_KEYS = ("kind", "body", "modes", "set")


@dataclass(frozen=True)
class Variant:
    """One model variant of a study.

    kind:      "nodal" (the case re-run with ``analysis``) or "modal" (``body`` reduced, then solved)
    analysis:  nodal: the [analysis] type it runs
    body:      modal: the body file (absolute path)
    overrides: nodal: case-file overrides; modal: body-file overrides, ``modes`` included as "modes"
    """

    name: str
    kind: str
    analysis: str | None = None
    body: str | None = None
    overrides: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """A validated study file: the reference cases, the compared points, the variants in file order."""

    source: str
    title: str
    cases: tuple[str, ...]            # absolute paths of the reference case files
    points: tuple[str, ...]
    variants: tuple[Variant, ...]
    text: str = field(default="", repr=False)

    def without_variants(self) -> "Study":
        """The study with its reference only (``--reference-only``: a batch job's first step)."""
        return Study(self.source, self.title, self.cases, self.points, (), self.text)

    def only(self, names) -> "Study":
        """The study with the named variants only (``--only``); unknown names are an InputError."""
        names = list(names or ())
        if not names:
            return self
        known = [v.name for v in self.variants]
        for n in names:
            if n not in known:
                raise InputError(f"--only {n!r}: {self.source} has no variant of that name (variants: {', '.join(known)})")
        return Study(self.source, self.title, self.cases, self.points,
                     tuple(v for v in self.variants if v.name in names), self.text)


def load_study(path: str) -> Study:
    """Read and validate a study file (every case and body file it names is read and checked too)."""
    raw, text = read_toml(path, "study file")
    return parse_study(raw, source=path, text=text)


def parse_study(raw: dict, source: str = "study", text: str = "") -> Study:
    """Validate the parsed TOML ``raw`` of a study file; paths are relative to ``source``'s folder."""
    from reduction.body_file import load_body_file
    from reference.case import load_case

    src = source
    known_keys(src, raw, TOP_KEYS, "the top level")
    base = os.path.dirname(os.path.abspath(src))
    ref = raw.get("reference")
    if not isinstance(ref, dict):
        raise InputError(f"{src}: missing [reference] table: give cases = [\"CASE.toml\", ...], the nomo reference "
                         "case files whose analyses are the reference")
    known_keys(src, ref, ("cases",), "[reference]")
    cases_arg = ref.get("cases")
    if not isinstance(cases_arg, list) or not cases_arg or not all(isinstance(c, str) for c in cases_arg):
        raise InputError(f"{src}: reference.cases = {cases_arg!r}: give a list of case files (relative to the study "
                         "file), e.g. cases = [\"../reference/antiroll_bar_lc3.toml\"]")
    cases, parsed = [], []
    for c in cases_arg:
        path = os.path.normpath(os.path.join(base, c))
        try:
            case = load_case(path)
        except InputError as exc:
            raise InputError(f"{src}: reference.cases names '{c}': {exc}") from None
        if case.analysis not in NODAL_ANALYSES:
            raise InputError(f"{src}: reference.cases names '{c}', whose analysis is {case.analysis!r}; a static "
                             f"study compares static solutions ({', '.join(NODAL_ANALYSES)})")
        cases.append(path)
        parsed.append((c, case))
    out = raw.get("outputs")
    if not isinstance(out, dict):
        raise InputError(f"{src}: missing [outputs] table: give points = [\"INTERFACE\", ...], the interfaces whose "
                         "motions are compared")
    known_keys(src, out, ("points",), "[outputs]")
    points = out.get("points")
    if not isinstance(points, list) or not points or not all(isinstance(p, str) for p in points):
        raise InputError(f"{src}: outputs.points = {points!r}: give a list of interface names, e.g. points = [\"p20\"]")
    if len(set(points)) != len(points):
        raise InputError(f"{src}: outputs.points = {points}: an interface is named twice")
    for c, case in parsed:
        for p in points:
            if p not in case.interfaces:
                raise InputError(f"{src}: outputs.points names '{p}', which case '{c}' does not define "
                                 f"(interfaces: {', '.join(case.interfaces)})")
    table = raw.get("variants")
    if not isinstance(table, dict) or not table:
        raise InputError(f"{src}: no [variants.NAME] tables: give at least one, e.g. [variants.A] kind = \"nodal\", "
                         "analysis = \"linear_static\"")
    variants = []
    for name, t in table.items():
        where = f"[variants.{name}]" if name.isidentifier() else f'[variants."{name}"]'
        if not isinstance(t, dict):
            raise InputError(f"{src}: {where} must be a table with kind = \"nodal\" or \"modal\"")
        kind = t.get("kind")
        if kind not in KINDS:
            raise InputError(f"{src}: {where} kind = {kind!r}: must be \"nodal\" (the case re-run with another "
                             "analysis) or \"modal\" (a body file reduced, then solved)")
        sets = t.get("set", {})
        if not isinstance(sets, dict):
            raise InputError(f"{src}: {where} set = {sets!r}: give a table of overrides, e.g. set = {{\"mesh.size\" = 0.01}}")
        if kind == "nodal":
            known_keys(src, t, NODAL_KEYS, where)
            analysis = t.get("analysis")
            if analysis not in NODAL_ANALYSES:
                raise InputError(f"{src}: {where} analysis = {analysis!r}: must be one of {', '.join(NODAL_ANALYSES)}")
            over = {"analysis.type": analysis, **sets}
            for c, _ in parsed:
                try:
                    load_case(os.path.normpath(os.path.join(base, c)), over)
                except InputError as exc:
                    raise InputError(f"{src}: {where} on case '{c}': {exc}") from None
            variants.append(Variant(name, "nodal", analysis=analysis, overrides=over))
            continue
        known_keys(src, t, MODAL_KEYS, where)
        body = t.get("body")
        if not isinstance(body, str):
            raise InputError(f"{src}: {where} needs body = \"BODY.toml\", the body file to reduce (relative to the "
                             "study file)")
        body_path = os.path.normpath(os.path.join(base, body))
        over = dict(sets)
        if "modes" in t:
            if not isinstance(t["modes"], dict):
                raise InputError(f"{src}: {where} modes = {t['modes']!r}: give the body file's [modes] keys as a "
                                 "table, e.g. modes = {eigen = 10}")
            over["modes"] = dict(t["modes"])
        try:
            bf = load_body_file(body_path, over)
        except InputError as exc:
            raise InputError(f"{src}: {where} body '{body}': {exc}") from None
        for c, case in parsed:
            for s in case.supports:
                if s.kind != "interface":
                    raise InputError(f"{src}: {where}: case '{c}' holds '{s.interface}' by a Dirichlet support (every "
                                     "node of the patch), which a reduced body cannot represent; give that support "
                                     "kind = \"interface\" in the case (the patch's rigid fit) for a modal study")
            for n in sorted(case.acted_on | set(points)):
                mine, theirs = bf.case.interfaces.get(n), case.interfaces[n]
                if not theirs.same_place(mine):
                    raise InputError(f"{src}: {where}: case '{c}' uses interface '{n}' (surface '{theirs.surface}'), "
                                     f"which body '{body}' "
                                     + ("does not define" if mine is None else f"defines as surface '{mine.surface}'")
                                     + "; the case's supports and loads act on the body's interfaces by name")
        variants.append(Variant(name, "modal", body=body_path, overrides=over))
    title = str(raw.get("title", os.path.splitext(os.path.basename(src))[0]))
    return Study(src, title, tuple(cases), tuple(points), tuple(variants), text)
