"""A gmsh session: initialise, run quietly, always finalise."""
from __future__ import annotations

import contextlib
import signal
import threading

import gmsh

_depth = 0  # gmsh 4.8 has no gmsh.isInitialized(): count nested sessions ourselves


def keep_ctrl_c() -> None:
    """Give Ctrl-C back to Python: importing gmsh sets SIGINT to SIG_DFL, which kills the process on the spot.

    With Python's handler a Ctrl-C during meshing takes effect when gmsh returns, as a KeyboardInterrupt
    that removes temporary files and lets `nomo` exit with status 130 and one line.
    """
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.SIG_DFL:
        signal.signal(signal.SIGINT, signal.default_int_handler)


keep_ctrl_c()


@contextlib.contextmanager
def gmsh_session(verbosity: int = 1, threads: int = 1):
    """Initialise gmsh for the duration of the block (finalised on every exit path).

    Sessions nest: an inner one reuses the outer one and clears the model.
    verbosity: gmsh's General.Verbosity (0 silent, 1 errors, 2 warnings, 5 everything).
    """
    global _depth
    if _depth == 0:
        # readConfigFiles=False keeps a user's ~/.gmshrc out of the geometry.
        gmsh.initialize([], False)
        keep_ctrl_c()
    _depth += 1
    try:
        gmsh.option.setNumber("General.Terminal", 1 if verbosity > 0 else 0)
        gmsh.option.setNumber("General.Verbosity", verbosity)
        gmsh.option.setNumber("General.NumThreads", threads)
        gmsh.clear()
        yield gmsh
    finally:
        _depth -= 1
        if _depth == 0:
            gmsh.finalize()
