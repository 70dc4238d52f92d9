"""In-process collective tests on MPI.COMM_WORLD: one rank in `make test`, two under `make test-mpi`."""
