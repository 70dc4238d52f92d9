"""Argument helpers shared by the sub-commands."""
from __future__ import annotations

from core.errors import InputError
from reference.materials import Material, material


def add_material_argument(p) -> None:
    """Add the repeatable --material option to the parser ``p``."""
    p.add_argument(
        "--material", action="append", default=[], metavar="M",
        help="library name (steel, aluminium, titanium, cfrp_qi, panel_sandwich) or E=..,nu=..,rho=.. "
             "for every volume; VOLUME:M for one volume (repeatable). Default: volumes are named after "
             "their library material.",
    )


def parse_materials(specs: list[str]) -> str | Material | dict | None:
    """--material values -> None (mesh defaults), one Material, or {volume: Material}."""
    if not specs:
        return None
    whole = [s for s in specs if ":" not in s]
    per_volume = [s for s in specs if ":" in s]
    if len(whole) > 1:
        raise InputError(f"--material given {len(whole)} times for all volumes ({', '.join(whole)}); "
                         "give one, or VOLUME:M per volume")
    if whole and per_volume:
        raise InputError("--material: give one material for all volumes or VOLUME:M per volume, not both")
    if whole:
        return material(whole[0])
    out = {}
    for spec in per_volume:
        vol, _, m = spec.partition(":")
        out[vol.strip()] = material(m)
    return out
