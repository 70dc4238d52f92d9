"""Rank-0 output: progress lines on stderr, results (tables, JSON) on stdout.

The communicator is passed in (any object with ``rank``, e.g. an mpi4py communicator); the bottom
layer never imports mpi4py. The command line makes one Console per command with ``COMM_WORLD``.
"""
from __future__ import annotations

import json
import sys
import time

__all__ = ["Console"]


class Console:
    """Rank-0 printing for one command: progress lines (stderr, with elapsed time), text and JSON (stdout)."""

    def __init__(self, comm, quiet: bool = False):
        self.comm = comm
        self.quiet = quiet
        self.t0 = time.perf_counter()

    @property
    def root(self) -> bool:
        """True on rank 0, the rank that prints."""
        return self.comm.rank == 0

    def progress(self, msg: str) -> None:
        """A progress line with elapsed time (stderr, rank 0, unless quiet)."""
        if self.root and not self.quiet:
            print(f"[{time.perf_counter() - self.t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    def out(self, text: str = "") -> None:
        """A line of results on stdout (rank 0)."""
        if self.root:
            print(text, flush=True)

    def json(self, obj) -> None:
        """``obj`` as indented JSON on stdout (rank 0); numpy arrays and scalars become lists and numbers."""
        if self.root:
            print(json.dumps(obj, indent=2, default=_default), flush=True)

    def elapsed(self) -> float:
        """Seconds since this console was made."""
        return time.perf_counter() - self.t0


def _default(obj):
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
