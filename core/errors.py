"""The exception hierarchy of nomo (the bottom layer: every package may raise these).

Every error that bad input can cause is an :class:`InputError` whose message
names the input, the value and the fix. Numerical failures that the
mathematics can detect (non-convergence, lost orthogonality) are
:class:`NumericalError` with the measured value in the message.
"""


class NomoError(Exception):
    """Base class of all errors nomo raises on purpose."""


class InputError(NomoError, ValueError):
    """Bad input: a file, an option or a parameter. The message names it and the fix."""


class MeshError(InputError):
    """A mesh that fails a check (missing group, inverted cell, interior patch...)."""


class NumericalError(NomoError, RuntimeError):
    """A solver did not deliver what the mathematics promises; the message says what was measured."""


class ConvergenceError(NumericalError):
    """An iterative solver (eigen, Newton) stopped before converging."""


class NumericalWarning(UserWarning):
    """A result that holds but is poorly conditioned or near a limit (resonance, buckling, locking).

    The message says what was measured and the fix; the computation goes on.
    """


class OutputError(NomoError):
    """An output could not be written (full disk, read-only place); the message names the file and the fix."""


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal (SIGINT, SIGTERM); ``signum`` says which (exit status 128 + signum)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
