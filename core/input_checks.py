"""Reading the TOML input files (case, body, scene files) and the checks they share.

Each check raises InputError naming the file, the key, the value and what is expected. Standard
library only, so input files parse and validate where PETSc and DOLFINx are absent.
"""
from __future__ import annotations

import math
import os
import tomllib

from core.errors import InputError

__all__ = ["boolean", "known_keys", "mode_count", "number", "parse_overrides", "read_toml", "set_dotted"]


def set_dotted(raw: dict, key: str, value) -> None:
    """Apply a ``--set a.b.c=value`` override to a parsed TOML tree."""
    parts = key.split(".")
    d = raw
    for p in parts[:-1]:
        d = d.setdefault(p, {})
        if not isinstance(d, dict):
            raise InputError(f"--set {key}: '{p}' is not a table")
    d[parts[-1]] = value


def parse_overrides(items, option: str = "--set", example: str = "modes.eigen=12") -> dict:
    """``["modes.eigen=12", "title=bar"]`` -> ``{"modes.eigen": 12, "title": "bar"}``: overrides for set_dotted.

    A value is read as a TOML value (numbers, booleans, arrays, inline tables, quoted strings);
    one that is not valid TOML stays the string as written. ``option`` and ``example`` name the
    command-line option in the message of an item without ``=``.
    """
    out = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"{option} '{item}': expected KEY=VALUE, e.g. {option} {example}")
        try:
            out[key.strip()] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = text
    return out


def known_keys(src, table, keys, where) -> None:
    """``table`` is a table whose keys are all in ``keys``."""
    if not isinstance(table, dict):
        raise InputError(f"{src}: {where} must be a table")
    for k in table:
        if k not in keys:
            raise InputError(f"{src}: unknown key '{k}' in {where} (known: {', '.join(keys)})")


def number(src, where, value, *, positive=False, nonnegative=False) -> float:
    """``value`` as a float if it is a finite number (> 0 with ``positive``, ≥ 0 with ``nonnegative``).

    InputError naming ``src: where`` and the value otherwise (booleans are not numbers).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{src}: {where} = {value!r}: must be a finite number")
    if positive and not value > 0:
        raise InputError(f"{src}: {where} = {value!r}: must be positive")
    if nonnegative and value < 0:
        raise InputError(f"{src}: {where} = {value!r}: must not be negative")
    return float(value)


def boolean(src, where, value) -> bool:
    """``value`` if it is true or false; InputError naming ``src: where`` otherwise."""
    if not isinstance(value, bool):
        raise InputError(f"{src}: {where} = {value!r}: must be true or false")
    return value


def available_memory_bytes() -> int | None:
    """The physical memory available now (bytes), or None where the system does not say."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def mode_count(where: str, n: int, n_dofs: int, fix: str, ranks: int = 1) -> None:
    """InputError unless ``n`` eigenpairs can be computed of a problem with ``n_dofs`` DOFs (before any solve).

    A Krylov–Schur solve keeps a basis of ncv = max(2n, n + 15) vectors of n_dofs entries: ncv must
    not exceed the DOFs, and the basis (8 bytes an entry, over all ``ranks``) must fit in half the
    memory this machine has available. ``where`` names the input (``--n 1000``, ``body.toml: [modes]
    eigen``); ``fix`` is the way to ask for fewer (e.g. "lower --n").
    """
    ncv = max(2 * n, n + 15)
    if ncv > n_dofs:
        most = max(0, min(n_dofs // 2, n_dofs - 15))
        raise InputError(f"{where} = {n}: the body has {n_dofs} DOFs, enough for at most {most} modes (the "
                         f"eigensolver's basis holds max(2n, n + 15) vectors); {fix} or refine the mesh")
    need = 8.0 * ncv * n_dofs
    avail = available_memory_bytes()
    if avail is None:
        return
    if need > 0.5 * avail:
        raise InputError(f"{where} = {n}: the eigensolver's basis of {ncv} vectors × {n_dofs} DOFs needs "
                         f"{need / 1e9:.3g} GB, more than half the {avail / 1e9:.3g} GB available; {fix}")


def read_toml(path: str, kind: str) -> tuple[dict, str]:
    """(parsed tree, text) of a TOML input file; ``kind`` names it in errors ("case file")."""
    if not os.path.isfile(path):
        raise InputError(f"{kind} '{path}' does not exist")
    with open(path, "rb") as fh:
        text = fh.read().decode("utf-8", errors="replace")
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
