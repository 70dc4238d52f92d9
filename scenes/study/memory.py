"""Peak memory of a study's variant: the process's resident-set high-water mark over the variant's run.

``getrusage(RUSAGE_SELF).ru_maxrss`` is the process's peak since it started, so on its own it says
nothing about a variant that ran after a bigger one. Linux resets that mark (and ``ru_maxrss`` with
it, for a single-threaded BLAS) when "5" is written to /proc/self/clear_refs; where that is allowed,
each variant's peak is its own. Where it is not, the value is the process's peak so far (an upper
bound), and ``source`` says so.
"""
from __future__ import annotations

import resource
import sys

__all__ = ["PeakMemory"]


class PeakMemory:
    """Measure the peak resident set of this process from ``start()`` to ``stop()`` (MiB)."""

    def __init__(self):
        self.reset = False

    def start(self) -> None:
        """Reset the high-water mark to the current resident set, where the kernel allows it."""
        try:
            with open("/proc/self/clear_refs", "w") as f:
                f.write("5")
            self.reset = True
        except OSError:
            self.reset = False

    def stop(self) -> tuple[float, str]:
        """(peak MiB, what it measures): ru_maxrss since ``start()`` if reset, else since the process began."""
        kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        mib = kib / (1024.0 * 1024.0) if sys.platform == "darwin" else kib / 1024.0     # macOS: bytes
        source = ("ru_maxrss of the process during this variant (reset through /proc/self/clear_refs)" if self.reset
                  else "ru_maxrss of the process since it started (an upper bound: no reset available)")
        return mib, source
