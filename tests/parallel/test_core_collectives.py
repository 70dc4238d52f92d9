"""The bottom layer's collective helpers on every rank: errors reach all ranks, output appears whole or not at all."""
from __future__ import annotations

import os

import pytest

from core.errors import InputError, NumericalError
from core.files import staged_files
from core.parallel import run_on_root


def test_root_result_reaches_every_rank(comm):
    assert run_on_root(comm, lambda: ("rank-0 work", comm.rank)) == ("rank-0 work", 0)


def test_a_root_error_is_raised_on_every_rank(comm):
    def fails():
        raise InputError("mesh file 'x.msh' does not exist")

    with pytest.raises(InputError, match="x.msh"):
        run_on_root(comm, fails)
    comm.Barrier()          # every rank got here: nobody is left waiting in the broadcast


def test_a_foreign_error_becomes_the_named_type_on_every_rank(comm):
    with pytest.raises(NumericalError, match="reading the mesh failed: ZeroDivisionError"):
        run_on_root(comm, lambda: 1 / 0, what="reading the mesh", error_type=NumericalError)


def test_staged_files_appear_when_every_rank_finished(comm, shared_dir):
    dest = [os.path.join(shared_dir, "out", "a.txt"), os.path.join(shared_dir, "out", "b.txt")]
    with staged_files(dest, comm) as temps:
        if comm.rank == 0:
            for t in temps:
                with open(t, "w") as f:
                    f.write("complete")
    assert all(open(d).read() == "complete" for d in dest)
    assert sorted(os.listdir(os.path.join(shared_dir, "out"))) == ["a.txt", "b.txt"]   # no stage left over


def test_staged_files_are_not_published_when_the_last_rank_fails(comm, shared_dir):
    """The last rank fails after rank 0 wrote its part: nothing is published, on any number of ranks."""
    dest = os.path.join(shared_dir, "result.h5")
    failing = comm.size - 1
    with pytest.raises(RuntimeError) if comm.rank == failing else _no_error():
        with staged_files([dest], comm) as (tmp,):
            if comm.rank == 0:
                with open(tmp, "w") as f:
                    f.write("rank 0's part")
            if comm.rank == failing:
                raise RuntimeError("rank failed half-way")
    comm.Barrier()
    assert not os.path.exists(dest)
    assert os.listdir(shared_dir) == []


class _no_error:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
