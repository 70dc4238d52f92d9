"""Output files that appear whole or not at all.

Every writer puts its files in a temporary folder beside the destination
and renames them into place once complete, so a failed run leaves no
half-written output. With MPI, rank 0 owns the folder and the renames; all
ranks write into it collectively.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

from mpi4py import MPI


@contextlib.contextmanager
def staged_files(destinations, comm=MPI.COMM_WORLD):
    """Yield temporary paths for ``destinations``; rename them all into place on success.

    Files are moved in the order given, so put files that others reference
    (an XDMF's .h5) before the files that reference them.
    """
    destinations = [os.path.abspath(os.fspath(d)) for d in destinations]
    stage = None
    if comm.rank == 0:
        parent = os.path.dirname(destinations[0]) or "."
        os.makedirs(parent, exist_ok=True)
        stage = tempfile.mkdtemp(prefix=".nomo-tmp-", dir=parent)
    stage = comm.bcast(stage, root=0)
    temps = [os.path.join(stage, os.path.basename(d)) for d in destinations]
    ok = False
    try:
        yield temps
        ok = True
    finally:
        comm.Barrier()
        if comm.rank == 0:
            if ok:
                for tmp, dest in zip(temps, destinations):
                    if os.path.exists(tmp):
                        os.makedirs(os.path.dirname(dest), exist_ok=True)
                        os.replace(tmp, dest)
            shutil.rmtree(stage, ignore_errors=True)
        comm.Barrier()
