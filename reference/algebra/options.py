"""PETSc's options database, set for one solve and restored after it (the one implementation).

Solvers here read their settings from the options database under a prefix (``nomo_eigen_``,
``nomo_solve_``...), so that a user's ``PETSC_OPTIONS`` or command-line ``-prefix_key value`` can
override any of them. :class:`OptionsScope` sets the defaults a solver needs where the database does
not already hold a value (the user's win), and deletes exactly those again afterwards, so that one
solve's defaults never leak into the next one.
"""
from __future__ import annotations

from petsc4py import PETSc

__all__ = ["OptionsScope", "slepc_reason"]


class OptionsScope:
    """Set ``values`` under ``prefix`` where the options database has none; :meth:`restore` removes them.

    Use as a context manager, or call :meth:`restore` in a ``finally`` of a longer solve.
    """

    def __init__(self, prefix: str, values: dict):
        self._opts = PETSc.Options()
        self.names: list[str] = []
        for key, value in values.items():
            name = prefix + key
            if not self._opts.hasName(name):          # options already in the database (PETSC_OPTIONS) win
                self._opts.setValue(name, value)
                self.names.append(name)

    def restore(self) -> None:
        """Delete the options this scope set (idempotent)."""
        for name in self.names:
            self._opts.delValue(name)
        self.names = []

    def __enter__(self) -> "OptionsScope":
        return self

    def __exit__(self, *exc) -> None:
        self.restore()


def slepc_reason(eps) -> str:
    """SLEPc's converged reason of ``eps`` by name and number, e.g. 'DIVERGED_ITS (-1)'."""
    from slepc4py import SLEPc

    code = eps.getConvergedReason()
    names = {v: k for k, v in vars(SLEPc.EPS.ConvergedReason).items() if isinstance(v, int) and not k.startswith("_")}
    return f"{names.get(code, 'unknown')} ({code})"
