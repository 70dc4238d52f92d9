"""Interface load sets: body-frame forces and moments at a body's interfaces, as a participation selection
takes them (``modes.select.loads``, reduction/body_file.py).

A load set is one state of the body's interface loads, e.g. those measured in a multibody run at a
static equilibrium (multibody.System.interface_loads: F, M on the body, in its frame, at each
interface's reference point). Given inline, as a list of tables, or as a TOML file of such tables::

    [[load_sets]]
    name = "panel3 at t = 249 s"                  # optional: names the set in messages and provenance
    [load_sets.interfaces]
    hinge_y0_a = [0.0, -120.0, 3.5, 2.0, 0.0, 0.0]  # Fx, Fy, Fz (N), Mx, My, Mz (N·m); or three forces
    pulley_y0 = [0.0, 240.0, 0.0]

Every interface named must be one of the body's; an interface left out carries no load; a set whose
loads are all zero is an error (it deforms nothing, so every share would be undefined).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

from core.errors import InputError
from core.input_checks import known_keys, read_toml

LOAD_SET_KEYS = ("name", "interfaces")
FILE_KEYS = ("title", "load_sets")


@dataclass(frozen=True)
class LoadSet:
    """One state of interface loads: {interface: (Fx, Fy, Fz, Mx, My, Mz)} in the body frame (N, N·m)."""

    name: str
    loads: dict

    def as_table(self) -> dict:
        """The set as a TOML/JSON table (what :func:`parse_load_sets` reads back)."""
        return {"name": self.name, "interfaces": {k: list(v) for k, v in self.loads.items()}}


def parse_load_sets(src: str, where: str, value, interfaces, base: str | None = None) -> tuple[tuple[LoadSet, ...], str | None]:
    """(load sets, file path or None) from ``value``: a list of load-set tables, or a TOML file of them.

    ``interfaces``: the body's interface names; ``base``: the folder a relative file name is resolved in.
    """
    path = None
    if isinstance(value, str):
        path = value if os.path.isabs(value) or base is None else os.path.normpath(os.path.join(base, value))
        raw, _ = read_toml(path, f"{where} loads file")
        known_keys(path, raw, FILE_KEYS, "the top level")
        value = raw.get("load_sets")
        src, where = path, "load_sets"
    if not isinstance(value, list) or not value or not all(isinstance(t, dict) for t in value):
        raise InputError(f"{src}: {where} = {value!r}: give load sets, a list of tables like "
                         "{name = \"after latching\", interfaces = {tip = [0.0, 100.0, 0.0, 0.0, 0.0, 0.0]}}, "
                         "or a TOML file of [[load_sets]] tables")
    names = tuple(interfaces)
    out = []
    for k, t in enumerate(value):
        at = f"{where}[{k}]"
        known_keys(src, t, LOAD_SET_KEYS, at)
        name = t.get("name", f"load set {k + 1}")
        if not isinstance(name, str):
            raise InputError(f"{src}: {at}.name = {name!r}: must be a string")
        table = t.get("interfaces")
        if not isinstance(table, dict) or not table:
            raise InputError(f"{src}: {at}.interfaces = {table!r}: give {{INTERFACE = [Fx, Fy, Fz, Mx, My, Mz]}} "
                             f"(N, N·m, body frame) for the loaded interfaces (interfaces: {', '.join(names)})")
        loads = {}
        for iface, v in table.items():
            if iface not in names:
                raise InputError(f"{src}: {at}.interfaces names '{iface}', which is not an interface of the body "
                                 f"(interfaces: {', '.join(names)})")
            ok = (isinstance(v, list) and len(v) in (3, 6)
                  and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v))
            if not ok:
                raise InputError(f"{src}: {at}.interfaces.{iface} = {v!r}: give [Fx, Fy, Fz, Mx, My, Mz] (N, N·m) "
                                 "or [Fx, Fy, Fz], finite numbers")
            loads[iface] = tuple(float(x) for x in v) + (0.0,) * (6 - len(v))
        if not any(x != 0.0 for v in loads.values() for x in v):
            raise InputError(f"{src}: {at} ('{name}'): every load is zero; such a set deforms nothing and selects "
                             "no mode: remove it or give its loads")
        out.append(LoadSet(name, loads))
    return tuple(out), path
