"""The `nomo` command line: the top of the stack (it spans every layer below it).

``cli.main`` parses the command and dispatches to ``cli.commands.<name>_cmd`` (which print through
``core.console``, the rank-0 output); ``cli.system_info`` says which BLAS, DOLFINx, PETSc, SLEPc
and MPI are in use. Only this package chooses ``MPI.COMM_WORLD``; the libraries below take a
``comm``. Run it as ``nomo`` (the installed script) or ``python -m cli``.
"""

__all__ = ["commands", "main", "system_info"]
