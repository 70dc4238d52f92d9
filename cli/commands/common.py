"""Argument helpers shared by the sub-commands."""
from __future__ import annotations

import os

from core.errors import InputError
from reference.materials import Material, material


def check_writable_output(path: str, option: str) -> None:
    """The folder of output ``path`` exists and takes new files (``option`` names it: ``-o out/bar.h5``)."""
    from core.files import check_output_folder

    check_output_folder(os.path.dirname(os.path.abspath(path)), f"{option} {path}")


def check_fe_places(*outputs: tuple[str, str]) -> None:
    """Before an FE command's work: every (path, option) output folder writable and the JIT cache usable."""
    from reference.dolfinx_compat import check_jit_cache

    for path, option in outputs:
        if path:
            check_writable_output(path, option)
    check_jit_cache()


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
