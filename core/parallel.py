"""MPI helpers of the bottom layer: work done on rank 0 whose result or error reaches every rank.

Library functions take ``comm`` explicitly; only the command line chooses ``COMM_WORLD``.
"""
from __future__ import annotations

from typing import Callable, TypeVar

from core.errors import NomoError

__all__ = ["run_on_root"]

T = TypeVar("T")


def run_on_root(comm, work: Callable[[], T], what: str = "", error_type: type[NomoError] = NomoError) -> T:
    """Run ``work()`` on rank 0 and return its result on every rank; raise its error on every rank.

    A :class:`NomoError` from ``work`` is re-raised as it is; any other exception becomes
    ``error_type("{what}: {type}: {message}")`` (the message names what failed), so that no rank
    waits in a later collective for a rank that died. Every rank must call this (it broadcasts).
    """
    result, error = None, None
    if comm.rank == 0:
        try:
            result = work()
        except NomoError as exc:
            error = exc
        except Exception as exc:  # noqa: BLE001 - must reach every rank, re-raised below
            prefix = f"{what} failed: " if what else ""
            error = error_type(f"{prefix}{type(exc).__name__}: {exc}")
    if comm.size > 1:
        result, error = comm.bcast((result, error), root=0)
    if error is not None:
        raise error
    return result
