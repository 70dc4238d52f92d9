"""The `nomo` command.

    nomo mesh NAME [--size H] [--order 1|2] [--hex|--tet] [--set key=value ...] -o FILE.msh
    nomo info FILE [--material M] [--json]      what a mesh file holds
    nomo info --system                          BLAS, DOLFINx, PETSc, SLEPc, MPI in use
    nomo modes FILE.msh [--material M] [--fix SURFACE ...] [--degree 1|2] [--n N] [-o OUT.xdmf] [--json]
    nomo reference CASE.toml [-o OUT.h5] [--set key=value ...] [--json]   a nodal reference solution
    nomo reduce BODY.toml [-o BODY.h5] [--exudyn BODY.npz] [--set key=value ...] [--json]   modal data
    nomo demo [-o DIR]                          the main job end to end on built-in defaults
    nomo plan SCENE.toml [--variant NAME] [--cache DIR] [--json]   what a scene needs computed, and what is cached
    nomo simulate SCENE.toml [-o DIR] [--variant NAME] [--set key=value ...] [--json]   compute what is missing, run

Every command validates its input before any work starts; errors name the
input, the value and the fix, and exit with status 2. Run under `mpirun -n N`
for the parallel commands (modes); output is printed by rank 0. Ctrl-C (SIGINT)
or SIGTERM stops a command with one line and status 130 or 143 (128 + the
signal); temporary files are removed on the way out.
"""
from __future__ import annotations

import argparse
import signal
import sys

from core.errors import InputError, Interrupted, NomoError


def _parser() -> argparse.ArgumentParser:
    from cli.commands import (
        demo_cmd,
        info_cmd,
        mesh_cmd,
        modes_cmd,
        plan_cmd,
        reduce_cmd,
        reference_cmd,
        simulate_cmd,
        study_cmd,
    )

    p = argparse.ArgumentParser(prog="nomo", description="Nodal reference solutions, modal reduction and "
                                "flexible multibody simulation (FEniCSx/PETSc/SLEPc).")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for mod in (mesh_cmd, info_cmd, modes_cmd, reference_cmd, reduce_cmd, demo_cmd, plan_cmd, simulate_cmd,
                study_cmd):
        mod.register(sub)
    return p


def main(argv=None) -> int:
    """Run `nomo ARGV` (default: sys.argv[1:]); the exit status: 0, 2 for input errors, 1 for failures."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    previous = _raise_on_sigterm()
    _one_line_warnings(args.command)
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        _report(f"nomo {args.command}: interrupted by {signal.Signals(signum).name}; no output of the unfinished "
                "step was kept (temporary files removed)")
        return 128 + int(signum)
    except InputError as exc:
        _report(f"nomo {args.command}: error: {exc}")
        return 2
    except NomoError as exc:
        _report(f"nomo {args.command}: failed: {exc}")
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _one_line_warnings(command: str) -> None:
    """Warnings (poor cells, a recomputed cache entry, ...) as one line each: `nomo CMD: warning: ...`."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"nomo {command}: warning: {message}", file=file or sys.stderr, flush=True)

    warnings.showwarning = show


def _raise_on_sigterm():
    """SIGTERM raises Interrupted (like Ctrl-C's KeyboardInterrupt), so writers' cleanup runs; the old handler."""
    def handler(signum, frame):
        raise Interrupted(signum)

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:          # not the main thread (main() called from a thread): leave signals alone
        return None


def _report(msg: str) -> None:
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        print(msg, file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
