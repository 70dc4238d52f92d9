"""Bending frequencies of a clamped steel bar against Euler–Bernoulli theory.

Bar 0.05 x 0.05 x 2.5 m (L/h = 50), E = 210 GPa, rho = 7850 kg/m^3, nu = 0
(no Poisson stiffening at the clamped face), clamped at end0. The reference
values are ω_n = (β_n L)² √(EI/(ρAL⁴)) with the cantilever roots β_n L =
1.87510407, 4.69409113, 7.85475744, 10.99554073 and I = h⁴/12, A = h²:
f_n = 6.684, 41.889, 117.29, 229.84 Hz; each bending frequency is a double mode
(square section). A converged 3D solid sits slightly below Euler–Bernoulli because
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
from reference.body_mesh import from_gmsh_model, read_msh
from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
from tests.conftest import run_nomo, run_nomo_json
from tests.reduction.scales import omega_max_sq
from tests.tolerances import eig_bound

E, RHO, H, L = 210e9, 7850.0, 0.05, 2.5
BETA_L = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073])


def euler_bernoulli_hz() -> np.ndarray:
    I, A = H**4 / 12, H**2
    return BETA_L**2 * math.sqrt(E * I / (RHO * A * L**4)) / (2 * math.pi)


def test_reference_values_match_the_quoted_ones():
    # The closed form reproduces the quoted numbers (6.684, 41.889, 117.29, 229.84 Hz), given to 4–5
    # figures: half a unit in their last place is at most 7.5e-5 of the value (6.684), hence 1e-4.
    assert np.allclose(euler_bernoulli_hz(), [6.684, 41.889, 117.29, 229.84], rtol=1e-4, atol=0)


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
    # Theory (module text): the Timoshenko offsets, up to −0.9 % for mode 4, and the discretisation error
    # of order-2 tetrahedra (O(h⁴) in the eigenvalues, h = 25 mm), far smaller, stay inside 1 %.
    assert np.all(np.abs(err) < 0.01), f"relative errors {np.round(err * 100, 3)} % exceed 1 %"
    # Double modes of the square section coincide but for the unstructured mesh's asymmetry: their split is
    # the difference of the two directions' discretisation errors (the Timoshenko offset is the same for
    # both), each positive (Rayleigh–Ritz: the FE solid is stiffer than the exact one) and inside the 1 %
    # above. 2e-3 is a cap well inside that, not a sharper derivation (theory-level, not round-off).
    assert np.allclose(f[0::2], f[1::2], rtol=2e-3, atol=0)
    assert out["n_dofs"] > 0 and out["ranks"] == 1 and out["wall_s"] > 0


@pytest.mark.mpi
@pytest.mark.roundoff
def test_two_ranks_give_the_serial_frequencies(bar_msh):
    serial = run_nomo_json(["modes", bar_msh, *MODES_ARGS])
    parallel = run_nomo_json(["modes", bar_msh, *MODES_ARGS], ranks=2)
    assert parallel["ranks"] == 2 and parallel["n_dofs"] == serial["n_dofs"]
    f1, f2 = np.array(serial["frequencies_hz"]), np.array(parallel["frequencies_hz"])
    # Same discrete problem assembled and solved in another order: each eigenvalue within
    # eig_bound(ω_max², ω²) of the exact one (the eigen tolerance 1e-10 on the residual enters squared),
    # a frequency half of that, twice for two runs. ω_max² of the free body (an upper bound of the
    # clamped one's) from the same mesh. This slender bar has ω_max²/ω₁² = 7e9: ~7e-4 for mode 1, falling
    # as 1/f² to ~6e-7 for mode 8 — a partition error (a lost or doubled cell contribution) shifts every
    # mode alike by ~1e-4 or more, which the higher modes catch.
    eb = elastic_body(read_msh(str(bar_msh), MPI.COMM_WORLD), degree=2, materials="E=210e9,nu=0,rho=7850")
    w2max = omega_max_sq(assemble_stiffness(eb), assemble_mass(eb))
    bound = eig_bound(w2max, (2 * math.pi * f1) ** 2)
    print("1 vs 2 ranks:", np.abs(f2 / f1 - 1), "bounds", bound)
    assert np.all(np.abs(f2 / f1 - 1) <= bound), (np.abs(f2 / f1 - 1), bound)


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
    discretisation's; 1.8–2.2 allows the O(h⁴) term and that offset (theory, not round-off).
    """
    ref = euler_bernoulli_hz()[0]
    sizes = [0.025, 0.0125]
    errs = [abs(_first_frequency(h, 1) / ref - 1) for h in sizes]
    assert errs[1] < errs[0], errs
    rate = math.log(errs[0] / errs[1]) / math.log(sizes[0] / sizes[1])
    assert 1.8 < rate < 2.2, f"observed convergence rate {rate:.2f}, expected 2 (errors {errs})"
