"""A DOLFINx body distributed over COMM_WORLD gives the numbers of the same body on one rank.

Every rank builds the clamped bar twice: on COMM_WORLD (distributed when run under `make test-mpi`)
and on COMM_SELF (the serial problem, each rank its own copy), and compares. On one rank the two are
the same computation; on two, the distributed assembly, the distributed MUMPS factorisation and
SLEPc's distributed Krylov–Schur meet the serial result to within the round-off of the two solves.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI

from meshes.options import MeshOptions
from meshes.primitives import build_bar
from reduction.modal_analysis import modal_analysis
from reference.body_mesh import from_gmsh_model
from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
from tests.reduction.scales import omega_max_sq
from tests.tolerances import eig_bound

STEEL = "E=210e9,nu=0.3,rho=7850"
L, H = 1.0, 0.05


def _bar(comm):
    """A clamped steel bar 1 m x 50 mm x 50 mm, Q2 hexahedra of 25 mm (about 6k DOFs)."""
    return from_gmsh_model(comm, lambda g: build_bar(MeshOptions(size=0.025, hex=True, order=2),
                                                     length=L, width=H, height=H), source="bar")


@pytest.fixture(scope="module")
def bars():
    """(distributed, serial) modal analyses of the clamped bar, 6 modes, and ω_max² of the serial one."""
    world = modal_analysis(_bar(MPI.COMM_WORLD), n=6, degree=2, materials=STEEL, fix=("end0",))
    serial = modal_analysis(_bar(MPI.COMM_SELF), n=6, degree=2, materials=STEEL, fix=("end0",))
    eb = elastic_body(_bar(MPI.COMM_SELF), degree=2, materials=STEEL)
    return world, serial, omega_max_sq(assemble_stiffness(eb), assemble_mass(eb))


@pytest.mark.roundoff
def test_distributed_frequencies_are_the_serial_ones(bars):
    world, serial, w2max = bars
    assert world.body.V.dofmap.index_map.size_global == serial.body.V.dofmap.index_map.size_global
    f_world, f_serial = world.frequencies_hz, serial.frequencies_hz
    # The same discrete pencil solved twice (other partition, other summation order): each eigenvalue is
    # within eig_bound(ω_max², ω²) of the exact one (backward error 1e3 ε on the pencil, relative to ω²),
    # a frequency within half of it, and two runs: 2 · ½ · eig_bound. A lost or doubled ghost contribution
    # moves every frequency by 1e-4 or more; the bound here is 2e-5 (modes 1, 2) to 7e-8 (modes 5, 6).
    bound = eig_bound(w2max, (2 * math.pi * f_serial) ** 2)
    err = np.abs(f_world / f_serial - 1)
    print("distributed vs serial:", err, "bounds", bound)
    assert np.all(err <= bound), (err, bound)
    # Every rank holds the same numbers (they come from one distributed solve).
    gathered = MPI.COMM_WORLD.allgather(f_world.tolist())
    assert all(g == gathered[0] for g in gathered)
