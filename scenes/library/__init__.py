"""Scenes and studies that ship with nomo, runnable by name: `nomo plan solar_array_deployment`,
`nomo study antiroll_bar_static` (studies live in studies/)."""
from __future__ import annotations

import os

from core.errors import InputError

__all__ = ["HERE", "STUDIES", "names", "path_for", "resolve", "resolve_study", "study_names"]

HERE = os.path.dirname(os.path.abspath(__file__))
STUDIES = os.path.join(HERE, "studies")


def names() -> list[str]:
    """The library scenes, by name (file name without .toml)."""
    return sorted(f[:-5] for f in os.listdir(HERE) if f.endswith(".toml"))


def path_for(name: str) -> str:
    """The scene file of library scene ``name``."""
    path = os.path.join(HERE, f"{name}.toml")
    if not os.path.isfile(path):
        raise InputError(f"scene '{name}' is neither a file nor a library scene (library: {', '.join(names())})")
    return path


def resolve(arg: str) -> str:
    """A scene argument: an existing file, else a library name."""
    if os.path.isfile(arg):
        return arg
    if arg.endswith(".toml") and os.sep in arg:
        raise InputError(f"scene file '{arg}' does not exist")
    return path_for(arg[:-5] if arg.endswith(".toml") else arg)


def study_names() -> list[str]:
    """The library studies, by name (file name without .toml)."""
    return sorted(f[:-5] for f in os.listdir(STUDIES) if f.endswith(".toml"))


def resolve_study(arg: str) -> str:
    """A study argument: an existing file, else a library study name."""
    if os.path.isfile(arg):
        return arg
    if arg.endswith(".toml") and os.sep in arg:
        raise InputError(f"study file '{arg}' does not exist")
    name = arg[:-5] if arg.endswith(".toml") else arg
    path = os.path.join(STUDIES, f"{name}.toml")
    if not os.path.isfile(path):
        raise InputError(f"study '{arg}' is neither a file nor a library study (library: {', '.join(study_names())})")
    return path

