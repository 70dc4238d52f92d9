"""Fixtures for tests that run on every rank of MPI.COMM_WORLD (``mpirun -n 2 python -m pytest tests/parallel``).

Every rank runs every test, so a test must make the same collective calls on every rank. A folder
that all ranks share comes from rank 0's ``tmp_path`` (each rank gets its own ``tmp_path``).
"""
from __future__ import annotations

import pytest


@pytest.fixture
def comm():
    """The communicator of the whole run: 1 rank under plain pytest, 2 under `make test-mpi`.

    mpi4py is imported here, not at module level: pytest loads this file in its main process when
    tests/parallel is named on the command line, and a main process that initialised MPI hands its
    singleton job variables to every xdist worker (see tests/conftest.py).
    """
    from mpi4py import MPI

    return MPI.COMM_WORLD


@pytest.fixture
def shared_dir(comm, tmp_path):
    """A folder every rank sees: rank 0's tmp_path, broadcast."""
    return comm.bcast(str(tmp_path) if comm.rank == 0 else None, root=0)
