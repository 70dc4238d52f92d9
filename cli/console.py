"""Rank-0 output: progress lines on stderr, results (tables, JSON) on stdout."""
from __future__ import annotations

import json
import sys
import time

from mpi4py import MPI


class Console:
    """Rank-0 output of a command on ``comm``: progress lines (stderr), results and JSON (stdout)."""

    def __init__(self, comm=MPI.COMM_WORLD, quiet: bool = False):
        self.comm = comm
        self.quiet = quiet
        self.t0 = time.perf_counter()

    @property
    def root(self) -> bool:
        """Whether this is rank 0 (the rank that prints)."""
        return self.comm.rank == 0

    def progress(self, msg: str) -> None:
        """A progress line with elapsed time (stderr, rank 0, unless quiet)."""
        if self.root and not self.quiet:
            print(f"[{time.perf_counter() - self.t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    def out(self, text: str = "") -> None:
        """A result line on stdout (rank 0)."""
        if self.root:
            print(text, flush=True)

    def json(self, obj) -> None:
        """``obj`` as indented JSON on stdout (rank 0; numpy arrays and scalars converted)."""
        if self.root:
            print(json.dumps(obj, indent=2, default=_default), flush=True)

    def elapsed(self) -> float:
        """Wall seconds since the console was made."""
        return time.perf_counter() - self.t0


def _default(obj):
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
