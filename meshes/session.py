"""A gmsh session: initialise, run quietly, always finalise."""
from __future__ import annotations

import contextlib

import gmsh


@contextlib.contextmanager
def gmsh_session(verbosity: int = 1, threads: int = 1):
    """Initialise gmsh for the duration of the block (finalised on every exit path).

    verbosity: gmsh's General.Terminal level (0 silent, 1 errors, 5 everything).
    """
    already = gmsh.isInitialized()
    if not already:
        gmsh.initialize(interruptible=False) if _has_interruptible() else gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 1 if verbosity > 0 else 0)
        gmsh.option.setNumber("General.Verbosity", verbosity)
        gmsh.option.setNumber("General.NumThreads", threads)
        gmsh.clear()
        yield gmsh
    finally:
        if not already:
            gmsh.finalize()


def _has_interruptible() -> bool:
    import inspect

    try:
        return "interruptible" in inspect.signature(gmsh.initialize).parameters
    except (TypeError, ValueError):
        return False
