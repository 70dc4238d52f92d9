"""PETSc and SLEPc in a job whose ranks split into groups that work apart (``nomo study --parallel variants``).

Two steps of the libraries are collective on all of MPI.COMM_WORLD whatever communicator the
work itself uses, so a rank that takes one of them alone waits for the others for ever:

* the first ``import petsc4py.PETSc`` runs PetscInitialize (collective on PETSC_COMM_WORLD);
* the first ``import slepc4py.SLEPc`` registers slepc4py's exit hook, which at interpreter exit
  cleans PETSc's garbage on COMM_WORLD (PetscGarbageCleanup: a communicator duplicate and an
  allreduce, collective). A rank that imported SLEPc (a group that ran an eigen solve: a
  reduction) enters it and the ranks that did not (a group that ran only nodal analyses) are
  already in MPI_Finalize: the job writes every result and then never ends. Measured with
  petsc4py/slepc4py 3.18 and OpenMPI 4.1 (2 ranks, one importing SLEPc: the job hangs at exit;
  both: it ends).

:func:`start_libraries` takes both steps on every rank before the split; :func:`free_group`
destroys the group's pending PETSc garbage (objects that Python freed on a communicator of more
than one rank wait in a per-communicator list for a collective cleanup) before the group's
communicator is freed, collectively on the group, so that none is left for a communicator that
no longer exists.
"""
from __future__ import annotations

__all__ = ["free_group", "start_libraries"]


def start_libraries(comm) -> None:
    """Initialise PETSc and SLEPc on every rank of ``comm`` (collective; call before ``comm.Split``)."""
    from petsc4py import PETSc  # noqa: F401 - imported for PetscInitialize, collective on COMM_WORLD
    from slepc4py import SLEPc  # noqa: F401 - imported for its exit hook, collective on COMM_WORLD

    comm.Barrier()


def free_group(sub) -> None:
    """Collect and destroy the PETSc garbage of the group communicator ``sub``, then free it (collective on ``sub``)."""
    import gc

    from petsc4py import PETSc

    gc.collect()                      # Python's unreachable PETSc objects into PETSc's garbage list first
    PETSc.garbage_cleanup(sub)
    sub.Free()
