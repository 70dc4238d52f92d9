"""Run the collective tests on every rank: ``mpirun -n 2 python -m tests.parallel [pytest args]``.

Every rank runs the same tests (they make the same collective calls). Rank 0 reports on the
terminal; the other ranks write their report to a log file and print it only if they failed,
so a failure on rank 1 alone is shown, and the exit code is the worst rank's.
"""
from __future__ import annotations

import os
import sys
import tempfile

import pytest
from mpi4py import MPI


def main(argv: list[str]) -> int:
    comm = MPI.COMM_WORLD
    folder = os.path.dirname(os.path.abspath(__file__))
    args = ["-p", "no:xdist", "-p", "no:cacheprovider", folder, *argv]
    if comm.rank == 0:
        print(f"tests/parallel on {comm.size} rank(s) of MPI.COMM_WORLD", flush=True)
        code = int(pytest.main(args))
    else:
        with tempfile.NamedTemporaryFile("w+", prefix=f"nomo-rank{comm.rank}-", suffix=".log") as log:
            saved = os.dup(1), os.dup(2)
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
            try:
                code = int(pytest.main(["-q", *args]))
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
            if code != 0:
                log.seek(0)
                print(f"---- rank {comm.rank} failed (pytest exit {code}); its report:\n{log.read()}", flush=True)
    worst = comm.allreduce(code, op=MPI.MAX)
    if comm.rank == 0 and worst != code:
        print(f"tests/parallel: another rank failed (pytest exit {worst})", flush=True)
    return worst


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
