"""The model of bench/bench_exudyn.py in both codes: the independent cross-check of our integrator.

One free-free lattice panel (5 Buckens modes) hinged to the ground, released horizontally under gravity,
0.2 s at Δt = 1e-3 s, ρ∞ = 0.9, in multibody.GeneralizedAlpha and in Exudyn's ObjectFFRFreducedOrder
(built from the lattice's nodes, M, K and our mode basis; hinge on MarkerSuperElementRigid of the edge
face, equal weights). Both are generalised-α with the same ρ∞ and step, so they share the leading
O(Δt²) error and differ only by the higher-order differences of their schemes (Lie group R³ × SO(3)
vs Euler parameters) and Newton tolerances. Measured (Exudyn 1.13.6): the hinge angles differ by
1.0e-8 rad and the corner deflections by 5.4e-9 m (6e-6 of its 0.88 mm peak), while each code's own discretisation error (Δt against Δt/2) is 9.8e-6 rad and 5.1e-6 m. The tolerances
1e-7 rad and 5e-8 m leave a factor ~10 above the measured difference and stay ~100x below the
discretisation error, so a wrong term of either code (an error of the size of the step's effect or
more) fails the test. Exudyn is optional (the `bench` extra, which `make setup` installs from PyPI where
it can): skipped where it is not importable.
"""
from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest
import scipy.linalg

from tests.conftest import ROOT
from tests.tolerances import EPS, solve_bound, sum_bound

T_END, DT = 0.2, 1e-3


def _bench():
    spec = importlib.util.spec_from_file_location("bench_exudyn", os.path.join(ROOT, "bench", "bench_exudyn.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def bench():
    return _bench()


@pytest.fixture(scope="module")
def model(bench):
    return bench.PanelModel(5)


@pytest.mark.roundoff
def test_model_is_the_benchmark_panel(bench, model):
    from multibody.benchmarks import lattice_panel_data

    ref = lattice_panel_data(5)
    # The same calls in the same process (a deterministic dense eigh): bitwise equal.
    assert np.array_equal(model.data["/modes/shapes"], ref["/modes/shapes"])
    assert model.faces["edge0"].size == model.faces["edge1"].size == 14
    Phi, M = model.Phi, model.lat.mass_matrix()
    n = M.shape[0]
    # Mass normalisation: each entry of ΦᵀMΦ is an n-term sum of magnitudes ≤ Σ m_i |φ_i|² = 1 (normalised).
    assert np.allclose(Phi.T @ M @ Phi, np.eye(5), rtol=0, atol=sum_bound(n, 1.0) + 4 * EPS)
    # Buckens frame: no coupling with the rigid motion. The couplings Σ m_i φ_i and Σ m_i x_i × φ_i vanish
    # because the elastic eigenvectors are M-orthogonal to the rigid ones; a computed eigenvector's component
    # along the rigid space is (backward error)·‖K̃‖/gap with K̃ = M^-1/2 K M^-1/2 and gap ≈ λ_7 (the rigid
    # eigenvalues are 0), i.e. κ = λ_max/λ_7. Its scale: Σ m_i |φ_i| ≤ √(m·Σ m_i|φ_i|²) = √m for the
    # translation, √m·max|x| for the rotation. Measured under five OpenBLAS kernels: 3.9e-11 to 1.0e-10
    # against this bound of 3.5e-7 (κ = 1.1e5, √m = 14.2); a body not in the Buckens frame has couplings
    # of order √m (here 14), eight decades above.
    lam = scipy.linalg.eigh(model.lat.stiffness_matrix(), M, eigvals_only=True,
                            subset_by_index=(n - 1, n - 1))[0]
    kappa = lam / (2 * np.pi * model.data.frequencies_hz[0]) ** 2
    mass = M.diagonal().sum() / 3
    r_max = np.linalg.norm(model.lat.nodes, axis=1).max()
    assert np.abs(model.data["/invariants/translational_coupling"]).max() < solve_bound(kappa, np.sqrt(mass))
    assert np.abs(model.data["/invariants/rotational_coupling"]).max() < solve_bound(kappa, np.sqrt(mass) * r_max)


def test_ours_and_exudyn_agree_on_the_hinged_panel(bench, model):
    exu = pytest.importorskip("exudyn")
    pytest.importorskip("exudyn.FEM")
    ours = bench.run_ours(model, 1, DT, T_END)
    theirs = bench.ExudynChain(exu, model, 1).run(DT, T_END)
    assert ours["t"].shape == theirs["t"].shape and np.allclose(ours["t"], theirs["t"], rtol=0, atol=DT * 1e-6)
    assert ours["angles"][-1, 0] > 0.1                                   # it fell (about 0.2 rad at 0.2 s)
    d = bench.compare(theirs, ours)
    assert d["angle"] < 1e-7, d
    assert d["corner"] < 5e-8, d
    assert d["peak"] > 1e-4, d                                           # the panel deforms: not vacuous


@pytest.mark.slow
def test_ours_and_exudyn_agree_on_the_fe_panel(bench, tmp_path_factory):
    """The same check on the FE panel of bench/cases/fe_panel.toml (P2 tets, 13.7k DOFs, 93-node Exudyn markers
    with the file's area weights). The test reduces the panel itself (`nomo reduce ... --exudyn` into a temporary
    folder: about a minute, hence `make test-slow`). The bounds are those of the lattice panel above and for
    the same reason: both codes are generalised-α at the same Δt and ρ∞, so they differ only by higher-order
    terms of their parametrisations and by the Newton tolerances, far below each code's own Δt error
    (~1e-5 rad over 0.2 s at Δt = 1e-3 s), which a wrong term of either code would exceed."""
    exu = pytest.importorskip("exudyn")
    pytest.importorskip("exudyn.FEM")
    h5, npz = bench.fe_panel_files(str(tmp_path_factory.mktemp("bench-exudyn")))
    model = bench.FEPanelModel(5, h5, npz)
    assert model.faces["edge0"].size == model.faces["edge1"].size == 93
    # The weights are areas divided by their 93-term sum: exact to γ_93.
    assert abs(model.weights["edge0"].sum() - 1.0) <= sum_bound(93, 1.0)
    ours = bench.run_ours(model, 1, DT, T_END)
    theirs = bench.ExudynChain(exu, model, 1).run(DT, T_END)
    assert np.allclose(ours["t"], theirs["t"], rtol=0, atol=DT * 1e-6)
    assert abs(ours["angles"][-1, 0]) > 0.1                              # it fell
    d = bench.compare(theirs, ours)
    assert d["angle"] < 1e-7, d
    assert d["corner"] < 5e-8, d
    assert d["peak"] > 1e-4, d
