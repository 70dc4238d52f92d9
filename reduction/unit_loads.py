"""The unit interface loads of a body: (name, nodal load Vec) for the chosen components.

A unit force (N) or moment (N·m) at an interface's reference point is one
column of its operator B (reference/interfaces.py); ``p20.Fz`` is the column
Fz of interface p20. Which components a joint carries is the caller's
(the paper's Step 1: the anti-roll bar's bushings and spherical joints carry
no moment, so forces only).
"""
from __future__ import annotations

from core.errors import InputError
from reference.components import LOAD_COMPONENTS

FORCES = LOAD_COMPONENTS[:3]


def unit_loads(interfaces, components=FORCES) -> list[tuple[str, object]]:
    """[(f"{interface}.{component}", Vec), ...] in interface order, then component order.

    interfaces: {name: Interface} or a sequence of Interface.
    components: a sequence of Fx, Fy, Fz, Mx, My, Mz for every interface, or
                {interface name: sequence} (interfaces not named there get none).
    """
    ifaces = list(interfaces.values()) if isinstance(interfaces, dict) else list(interfaces)
    names = [i.name for i in ifaces]
    if isinstance(components, dict):
        unknown = sorted(set(components) - set(names))
        if unknown:
            raise InputError(f"unit loads: components given for interface(s) {', '.join(unknown)}, which are not "
                             f"among the interfaces ({', '.join(names)})")
        per = {n: tuple(components.get(n, ())) for n in names}
    else:
        per = {n: tuple(components) for n in names}
    out = []
    for iface in ifaces:
        comps = per[iface.name]
        bad = [c for c in comps if c not in LOAD_COMPONENTS]
        if bad or len(set(comps)) != len(comps):
            raise InputError(f"unit loads of interface '{iface.name}': components {list(comps)} — each must be one "
                             f"of {', '.join(LOAD_COMPONENTS)}, each once")
        for c in comps:
            out.append((f"{iface.name}.{c}", iface.columns[LOAD_COMPONENTS.index(c)]))
    if not out:
        raise InputError("unit loads: no components chosen (e.g. components=('Fx', 'Fy', 'Fz'))")
    return out
