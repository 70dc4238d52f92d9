"""The bottom layer: what every package may use and that imports none of them.

* :mod:`core.errors` — the exception hierarchy (input errors name the input, the value and the fix);
* :mod:`core.parallel` — work on rank 0 whose result or error reaches every rank;
* :mod:`core.files` — atomic output (one file, or several written by all ranks);
* :mod:`core.input_checks` — reading TOML input files and the checks they share (keys, numbers, --set);
* :mod:`core.console` — rank-0 output: progress lines with elapsed time, tables, JSON.

It depends on the standard library only (mpi4py objects are passed in, never imported here).
"""
from core.errors import ConvergenceError, InputError, MeshError, NomoError, NumericalError

__all__ = ["ConvergenceError", "InputError", "MeshError", "NomoError", "NumericalError"]
