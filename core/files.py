"""Output files that appear whole or not at all (the one implementation of atomic writing).

Every writer puts its output in a temporary file or folder beside the destination and renames it
into place once complete, so a failed or killed run leaves no half-written destination file.

* :func:`atomic_file` — one file written by one process: a temporary name in the destination's
  folder (same file system, so the rename is atomic), given the permissions of a normally created
  file, renamed on success and removed on failure.
* :func:`staged_files` — several files written by all MPI ranks together: rank 0 owns a temporary
  folder beside the first destination and renames the files into place in the order given.
* :func:`write_bytes` — bytes built in memory (an HDF5 file image) written to a temporary file;
  a full disk or a write refused becomes an :class:`~core.errors.OutputError` naming the file,
  the space needed and the fix (the bytes never reach a library that cannot recover from it).
* :func:`check_output_folder` — a folder can take new files (checked before long work starts).
* :func:`file_lock` — an exclusive ``fcntl`` lock, so that concurrent runs compute a result once.

A killed process (SIGKILL, a node lost) cannot remove its temporaries; their names carry the
owner (``~nomo<host>.<pid>~``), and the next write into the same folder removes those whose
process on this host no longer runs (:func:`remove_stale_temporaries`).
"""
from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import shutil
import socket
import tempfile

from core.errors import InputError, OutputError

__all__ = ["atomic_file", "check_output_folder", "file_lock", "owner_tag", "publish", "remove_stale_temporaries",
           "staged_files", "write_bytes"]

#: errno values that mean "the device cannot take more bytes"
_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}
_OWNER = re.compile(r"~nomo([0-9a-f]{8})\.(\d+)~")


def _host() -> str:
    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]


def owner_tag() -> str:
    """``~nomo<host hash>.<pid>~``: put in every temporary name, so a later run can tell a stale one."""
    return f"~nomo{_host()}.{os.getpid()}~"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:       # another user's live process
        return True
    return True


def remove_stale_temporaries(folder: str) -> list[str]:
    """Remove the temporaries in ``folder`` left by killed nomo processes of this host; return their names.

    Only names with an owner tag (:func:`owner_tag`) whose process no longer runs are removed: a
    concurrent run's temporaries, or those of another host sharing the folder, are left alone.
    """
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    host = _host()
    for name in names:
        m = _OWNER.search(name)
        if not name.startswith(".") or m is None or m.group(1) != host or _alive(int(m.group(2))):
            continue
        path = os.path.join(folder, name)
        try:
            if os.path.isdir(path) and not os.path.islink(path):
                shutil.rmtree(path)
            else:
                os.unlink(path)
            removed.append(name)
        except OSError:
            pass
    return removed


def write_error(path: str, exc: OSError, size: int | None = None) -> OutputError:
    """The OutputError for an OSError raised while writing ``path`` (a full disk, a refused write)."""
    path = os.path.abspath(path)
    folder = os.path.dirname(path)
    if os.path.basename(folder).startswith(".") and _OWNER.search(os.path.basename(folder)):
        folder = os.path.dirname(folder)               # a staged file: name its destination
        path = os.path.join(folder, os.path.basename(path))
    if exc.errno in _FULL:
        try:
            free = shutil.disk_usage(folder).free
            room = f"{free / 1e6:.3g} MB free"
        except OSError:
            room = "free space unknown"
        need = f", {size / 1e6:.3g} MB needed" if size is not None else ""
        return OutputError(f"writing {path}: no space left on the device ({room}{need}); free space there or "
                           f"write to another folder (-o / --cache)")
    return OutputError(f"writing {path}: {exc.strerror or exc} ({errno.errorcode.get(exc.errno, exc.errno)}); "
                       f"check that '{folder}' is writable or write to another folder (-o / --cache)")


def check_output_folder(folder: str, name: str, create: bool = False) -> None:
    """InputError unless ``folder`` can take new files (a file is created and removed there).

    ``name`` says how the user gave it (``-o out/bar.h5``, ``--cache DIR``); ``create``: a folder
    that does not exist is made (its parent must exist). Done before long work, so a read-only or
    missing place fails in seconds, not after the solve.
    """
    folder = os.path.abspath(folder)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise InputError(f"{name}: '{folder}' is a file, not a folder; give a folder")
    if not os.path.isdir(folder):
        if not create or not os.path.isdir(os.path.dirname(folder)):
            raise InputError(f"{name}: folder '{folder}' does not exist; create it first")
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{name}: cannot create folder '{folder}' ({exc.strerror}); give a writable place") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=f".nomo-probe-{owner_tag()}", dir=folder)
    except OSError as exc:
        raise InputError(f"{name}: folder '{folder}' is not writable ({exc.strerror}); give a writable folder "
                         "or change its permissions") from None
    os.close(fd)
    os.unlink(probe)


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
    gmsh pick the format from it) and carries the owner tag. The destination's folder must exist;
    stale temporaries of killed runs in it are removed first.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    remove_stale_temporaries(folder)
    try:
        fd, tmp = tempfile.mkstemp(prefix=prefix + owner_tag(), suffix=suffix, dir=folder)
    except OSError as exc:
        raise write_error(path, exc) from None
    os.close(fd)
    try:
        yield tmp
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_bytes(path, data: bytes, prefix: str = ".nomo-tmp-") -> None:
    """Write ``data`` to ``path`` atomically; a full disk or refused write is an OutputError, no file left."""
    path = os.fspath(path)
    with atomic_file(path, prefix=prefix) as tmp:
        try:
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            os.truncate(tmp, 0)           # free what the partial write took, so the message says what is free
            raise write_error(path, exc, len(data)) from None


@contextlib.contextmanager
def file_lock(path: str):
    """Hold an exclusive lock on ``path`` (created if missing) while the block runs; waits for another holder.

    The lock file stays (it is empty and reused; removing a locked file would let two runs lock two
    files). POSIX ``fcntl`` locks: processes on one host, and NFS with a lock daemon.
    """
    import fcntl

    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        try:
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)


@contextlib.contextmanager
def staged_files(destinations, comm):
    """Yield temporary paths for ``destinations``; rename them all into place on success.

    Files are moved in the order given, so put files that others reference
    (an XDMF's .h5) before the files that reference them. Collective over ``comm``.
    """
    destinations = [os.path.abspath(os.fspath(d)) for d in destinations]
    stage, error = None, None
    if comm.rank == 0:
        parent = os.path.dirname(destinations[0]) or "."
        try:
            os.makedirs(parent, exist_ok=True)
            remove_stale_temporaries(parent)
            stage = tempfile.mkdtemp(prefix=".nomo-tmp-" + owner_tag(), dir=parent)
        except OSError as exc:
            error = write_error(destinations[0], exc)
    stage, error = comm.bcast((stage, error), root=0)
    if error is not None:
        raise error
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
