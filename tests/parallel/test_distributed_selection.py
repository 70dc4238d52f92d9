"""Model E from interface loads on a body distributed over COMM_WORLD (`make test-mpi`: 2 ranks).

The two checks of tests/reduction/test_participation_loads.py, run on every rank of the world
communicator: the free-free factors meet the closed form q_k = φ_kᵀf/ω_k² (computed from the
distributed eigenmodes within their own residual bound), and the same tip load given as a case file
and as a load set selects the same modes with the same factors. On one rank they are the serial tests.
"""
from __future__ import annotations

from tests.reduction.test_participation_loads import test_free_free_factors_are_the_closed_form_ones as _closed_form
from tests.reduction.test_participation_loads import test_loads_and_a_case_file_select_the_same_modes as _both_ways


def test_distributed_free_free_factors_are_the_closed_form_ones(tmp_path):
    _closed_form(tmp_path)


def test_distributed_loads_and_case_file_select_alike(tmp_path):
    _both_ways(tmp_path)
