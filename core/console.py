"""Rank-0 output: progress lines on stderr, results (tables, JSON) on stdout.

The communicator is passed in (any object with ``rank``, e.g. an mpi4py communicator); the bottom
layer never imports mpi4py. The command line makes one Console per command with ``COMM_WORLD``.

Long loops (the integrator, nodal transients, a reduction's load cases) measure themselves with a
:class:`Meter`: its lines say how far (percentage), how fast (rate) and how long still (ETA). They are
:class:`MeterLine` strings, so that any progress callable passes them on unchanged; a Console shows
them in place (one line rewritten, ``\r``) when stderr is a terminal, and as plain lines otherwise
(a log file, a pipe, a batch job: every line kept, no control characters).
"""
from __future__ import annotations

import json
import sys
import time

__all__ = ["Console", "Meter", "MeterLine", "format_duration"]


class MeterLine(str):
    """A progress line from a :class:`Meter` (a str: shown in place on a terminal, as a plain line elsewhere)."""


def format_duration(seconds: float) -> str:
    """'42 s', '3 min 05 s', '2 h 07 min' ('?' when not finite)."""
    if not (seconds == seconds) or seconds in (float("inf"), float("-inf")):
        return "?"
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


class Meter:
    """Percentage, rate and estimated time left of a loop of ``total`` units (steps, simulated seconds, cases).

    ``line(done, what)`` gives "what: 42.0 % (420 of 1000 steps), 35.2 steps/s, ETA 16 s"; the rate is
    done/elapsed since the meter was made (``clock``: seconds, a monotonic clock), the ETA
    (total − done)/rate. ``every_s``: :meth:`due` says whether a line is due (at most one per
    ``every_s`` s of wall time, and always at the end).
    """

    def __init__(self, total: float, unit: str = "steps", every_s: float = 10.0, clock=time.perf_counter):
        self.total = float(total)
        self.unit = unit
        self.every_s = float(every_s)
        self.clock = clock
        self.t0 = clock()
        self._last = None

    def due(self, done: float) -> bool:
        """Whether a line is due now (the first call, then every ``every_s`` s, and when done reaches total)."""
        now = self.clock()
        if self._last is None or now - self._last >= self.every_s or done >= self.total:
            self._last = now
            return True
        return False

    def line(self, done: float, what: str = "") -> MeterLine:
        """The line for ``done`` units of ``total`` (see the class docstring)."""
        elapsed = max(self.clock() - self.t0, 1e-12)
        rate = done / elapsed
        pct = 100.0 * done / self.total if self.total > 0 else 100.0
        eta = (self.total - done) / rate if rate > 0 else float("inf")
        head = f"{what}: " if what else ""
        return MeterLine(f"{head}{pct:5.1f} % ({done:.6g} of {self.total:.6g} {self.unit}), "
                         f"{rate:.3g} {self.unit}/s, ETA {format_duration(eta) if done < self.total else '0 s'}")


class Console:
    """Rank-0 printing for one command: progress lines (stderr, with elapsed time), text and JSON (stdout)."""

    def __init__(self, comm, quiet: bool = False, stream=None):
        self.comm = comm
        self.quiet = quiet
        self.t0 = time.perf_counter()
        self.stream = stream             # None: sys.stderr at the time of printing
        self._open = False               # a meter line is shown in place and not yet ended

    @property
    def root(self) -> bool:
        """True on rank 0, the rank that prints."""
        return self.comm.rank == 0

    def progress(self, msg: str) -> None:
        """A progress line with elapsed time (stderr, rank 0, unless quiet).

        A :class:`MeterLine` on a terminal rewrites the line in place until the next other line.
        """
        if not self.root or self.quiet:
            return
        stream = self.stream or sys.stderr
        text = f"[{time.perf_counter() - self.t0:7.1f} s] {msg}"
        live = isinstance(msg, MeterLine) and getattr(stream, "isatty", lambda: False)()
        if live:
            stream.write("\r\x1b[2K" + text)
            stream.flush()
            self._open = True
            return
        self._end_live_line()
        print(text, file=stream, flush=True)

    def _end_live_line(self) -> None:
        if self._open:
            (self.stream or sys.stderr).write("\n")
            self._open = False

    def out(self, text: str = "") -> None:
        """A line of results on stdout (rank 0)."""
        if self.root:
            self._end_live_line()
            print(text, flush=True)

    def json(self, obj) -> None:
        """``obj`` as indented JSON on stdout (rank 0); numpy arrays and scalars become lists and numbers."""
        if self.root:
            self._end_live_line()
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
