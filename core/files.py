"""Output files that appear whole or not at all (the one implementation of atomic writing).

Every writer puts its output in a temporary file or folder beside the destination and renames it
into place once complete, so a failed or killed run leaves no half-written destination file.

* :func:`atomic_file` — one file written by one process: a temporary name in the destination's
  folder (same file system, so the rename is atomic), given the permissions of a normally created
  file, renamed on success and removed on failure.
* :func:`staged_files` — several files written by all MPI ranks together: rank 0 owns a temporary
  folder beside the first destination and renames the files into place in the order given.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

__all__ = ["atomic_file", "publish", "staged_files"]


def publish(tmp: str, path: str) -> None:
    """Give ``tmp`` the permissions of a normally created file (mkstemp makes it 0600) and rename it to ``path``."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_file(path, prefix: str = ".nomo-tmp-", suffix: str | None = None):
    """Yield a temporary path beside ``path``; on success rename it to ``path``, on failure remove it.

    The temporary name keeps the destination's extension unless ``suffix`` is given (writers such as
    gmsh pick the format from it). The destination's folder must exist.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=folder)
    os.close(fd)
    try:
        yield tmp
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextlib.contextmanager
def staged_files(destinations, comm):
    """Yield temporary paths for ``destinations``; rename them all into place on success.

    Files are moved in the order given, so put files that others reference
    (an XDMF's .h5) before the files that reference them. Collective over ``comm``.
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
        # Published only if every rank finished its part: a rank that failed leaves its files incomplete.
        ok = all(comm.allgather(ok))
        if comm.rank == 0:
            if ok:
                for tmp, dest in zip(temps, destinations):
                    if os.path.exists(tmp):
                        os.makedirs(os.path.dirname(dest), exist_ok=True)
                        os.replace(tmp, dest)
            shutil.rmtree(stage, ignore_errors=True)
        comm.Barrier()
