"""Bending frequencies of a clamped steel bar against Euler–Bernoulli theory.

Bar 0.05 x 0.05 x 2.5 m (L/h = 50), E = 210 GPa, rho = 7850 kg/m^3, nu = 0
(no Poisson stiffening at the clamped face), clamped at end0. The reference
values in shared/notes/references.md are ω_n = (β_n L)² √(EI/(ρAL⁴)) with the
cantilever roots β_n L; each bending frequency is a double mode (square
section). A converged 3D solid sits slightly below Euler–Bernoulli because
of shear and rotary inertia (Timoshenko: −0.03 %, −0.2 %, −0.4 %, −0.9 % for
modes 1–4 at L/h = 50), which is why the tolerance is 1 % and not tighter.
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
from tests.conftest import run_nomo, run_nomo_json

E, RHO, H, L = 210e9, 7850.0, 0.05, 2.5
BETA_L = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073])


def euler_bernoulli_hz() -> np.ndarray:
    I, A = H**4 / 12, H**2
    return BETA_L**2 * math.sqrt(E * I / (RHO * A * L**4)) / (2 * math.pi)


def test_reference_values_match_the_notes():
    # The closed form reproduces the notes' numbers (6.684, 41.889, 117.29, 229.84 Hz).
    assert np.allclose(euler_bernoulli_hz(), [6.684, 41.889, 117.29, 229.84], rtol=2e-4)


@pytest.fixture(scope="module")
def bar_msh(tmp_path_factory):
    path = tmp_path_factory.mktemp("bar") / "bar.msh"
    run_nomo(["mesh", "bar", "--set", "length=2.5", "--set", "width=0.05", "--set", "height=0.05",
              "--order", "2", "-o", path])
    return path


MODES_ARGS = ["--material", "E=210e9,nu=0,rho=7850", "--fix", "end0", "--degree", "2", "--n", "8"]


def test_clamped_bar_bending_within_one_percent(bar_msh):
    """The issue's command as written: order-2 elements, 8 modes = 4 double bending modes."""
    out = run_nomo_json(["modes", bar_msh, *MODES_ARGS])
    f = np.array(out["frequencies_hz"])
    assert f.shape == (8,)
    ref = np.repeat(euler_bernoulli_hz(), 2)
    err = f / ref - 1
    assert np.all(np.abs(err) < 0.01), f"relative errors {np.round(err * 100, 3)} % exceed 1 %"
    # Double modes of the square section coincide to the mesh's asymmetry.
    assert np.allclose(f[0::2], f[1::2], rtol=2e-3)
    assert out["n_dofs"] > 0 and out["ranks"] == 1 and out["wall_s"] > 0


@pytest.mark.mpi
def test_two_ranks_give_the_serial_frequencies(bar_msh):
    serial = run_nomo_json(["modes", bar_msh, *MODES_ARGS])
    parallel = run_nomo_json(["modes", bar_msh, *MODES_ARGS], ranks=2)
    assert parallel["ranks"] == 2 and parallel["n_dofs"] == serial["n_dofs"]
    f1, f2 = np.array(serial["frequencies_hz"]), np.array(parallel["frequencies_hz"])
    # Same discrete problem, eigen tolerance 1e-10 on the residual -> eigenvalues agree to ~1e-12.
    assert np.max(np.abs(f2 / f1 - 1)) < 1e-8, np.abs(f2 / f1 - 1)


def _first_frequency(size: float, degree: int) -> float:
    body = from_gmsh_model(
        MPI.COMM_WORLD,
        lambda g: build_bar(MeshOptions(size=size, hex=True, order=degree), length=L, width=H, height=H),
        source="bar",
    )
    ma = modal_analysis(body, n=2, degree=degree, materials="E=210e9,nu=0,rho=7850", fix=("end0",))
    return float(ma.frequencies_hz[0])


def test_error_falls_with_mesh_refinement_at_the_expected_rate():
    """Trilinear hexahedra (degree 1): the frequency error falls as h² (eigenvalue error O(h^2p)).

    Against Euler–Bernoulli the 3D offset (−0.03 % for mode 1) is far below
    the discretisation errors here (several %), so the observed rate is the
    discretisation's.
    """
    ref = euler_bernoulli_hz()[0]
    sizes = [0.025, 0.0125]
    errs = [abs(_first_frequency(h, 1) / ref - 1) for h in sizes]
    assert errs[1] < errs[0], errs
    rate = math.log(errs[0] / errs[1]) / math.log(sizes[0] / sizes[1])
    assert 1.8 < rate < 2.2, f"observed convergence rate {rate:.2f}, expected 2 (errors {errs})"
