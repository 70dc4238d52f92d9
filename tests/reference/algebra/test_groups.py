"""reference/algebra/groups.py: a job whose ranks split into groups ends, whichever group used SLEPc.

Under `mpirun -n 2`, two groups of one rank: group 1 alone solves an eigenproblem with SLEPc (the first
SLEPc import of the job), group 0 uses no PETSc at all, as when one group reduces a body and the other
runs a nodal analysis. slepc4py's exit hook cleans PETSc's garbage on COMM_WORLD, collectively: without
start_libraries before the split only rank 1 enters it, rank 0 waits in MPI_Finalize, and the job never
ends (then the timeout fails the test). The eigenvalue is checked against its closed form, so that the
group's solve is a real one.
"""
from __future__ import annotations

import pytest

from tests.conftest import run_python

CODE = """
from mpi4py import MPI
from reference.algebra.groups import free_group, start_libraries

comm = MPI.COMM_WORLD
start_libraries(comm)
sub = comm.Split(comm.rank % 2, comm.rank)
if comm.rank == 1:
    from petsc4py import PETSc
    from slepc4py import SLEPc
    n = 20                                  # the 1-D Laplacian tridiag(-1, 2, -1): λ_min = 2 - 2 cos(π/(n+1))
    A = PETSc.Mat().createAIJ([n, n], nnz=3, comm=sub)
    for i in range(n):
        A[i, i] = 2.0
        if i > 0:
            A[i, i - 1] = -1.0
        if i < n - 1:
            A[i, i + 1] = -1.0
    A.assemble()
    eps = SLEPc.EPS().create(sub)
    eps.setOperators(A)
    eps.setProblemType(SLEPc.EPS.ProblemType.HEP)
    eps.setWhichEigenpairs(SLEPc.EPS.Which.SMALLEST_REAL)
    eps.setTolerances(1e-12, 1000)
    eps.solve()
    print(f"lambda_min {eps.getEigenvalue(0).real!r}", flush=True)   # one write: ranks share stdout
    eps.destroy()
    A.destroy()
free_group(sub)
print(f"rank {comm.rank} done", flush=True)            # one write per line (print(a, b) writes its parts apart)
"""


@pytest.mark.mpi
def test_a_job_whose_groups_use_slepc_unevenly_ends():
    import math
    import re

    proc = run_python(CODE, ranks=2, timeout=120)          # the hang shows as subprocess.TimeoutExpired
    assert "rank 0 done" in proc.stdout and "rank 1 done" in proc.stdout
    lam = float(re.search(r"lambda_min (\S+)", proc.stdout).group(1))
    # a symmetric eigenvalue to the solver's tolerance 1e-12 (relative), of a matrix of norm <= 4
    assert abs(lam - (2 - 2 * math.cos(math.pi / 21))) <= 4 * 1e-12 * 10
