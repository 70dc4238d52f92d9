"""HDF5 files built in memory and written whole (result files, modal data, simulation results).

h5py writes a file piece by piece; when the disk fills up mid-write, HDF5's error is followed by the
close of a half-written file, which crashes the process (PETSc reports signal 11, MPI_ABORT). Built
in memory (h5py's ``core`` driver without a backing store), the file's image is written with plain
file I/O by :func:`core.files.write_bytes`: a full disk is then an OutputError naming the file and the
fix, and the temporary is removed. The files nomo writes this way are small next to the data they
come from (a modal data file holds reduced matrices; a result file holds interface histories).
"""
from __future__ import annotations

import contextlib
import itertools

__all__ = ["hdf5_image", "hdf5_in_memory", "write_hdf5"]

_names = itertools.count()


@contextlib.contextmanager
def hdf5_in_memory():
    """An h5py File held in memory only; take its bytes with :func:`hdf5_image` before the block ends."""
    import h5py

    f = h5py.File(f"nomo-in-memory-{next(_names)}.h5", "w", driver="core", backing_store=False)
    try:
        yield f
    finally:
        f.close()


def hdf5_image(f) -> bytes:
    """The bytes of the in-memory HDF5 file ``f`` (from hdf5_in_memory)."""
    f.flush()
    return bytes(f.id.get_file_image())


def write_hdf5(path: str, fill, prefix: str = ".nomo-tmp-") -> None:
    """Build an HDF5 file in memory with ``fill(f)`` and write it to ``path`` atomically (core.files.write_bytes)."""
    from core.files import write_bytes

    with hdf5_in_memory() as f:
        fill(f)
        image = hdf5_image(f)
    write_bytes(path, image, prefix=prefix)
