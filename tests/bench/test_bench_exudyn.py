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
more) fails the test. Exudyn is optional: skipped where it is not importable.
"""
from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

from tests.conftest import ROOT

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


def test_model_is_the_benchmark_panel(bench, model):
    from multibody.benchmarks import lattice_panel_data

    ref = lattice_panel_data(5)
    assert np.allclose(model.data["/modes/shapes"], ref["/modes/shapes"], rtol=0, atol=1e-14)
    assert model.faces["edge0"].size == model.faces["edge1"].size == 14
    Phi, M = model.Phi, model.lat.mass_matrix()
    assert np.allclose(Phi.T @ M @ Phi, np.eye(5), atol=1e-10)          # mass-normalised
    # Buckens frame: no coupling with the rigid motion (translation, rotation)
    assert np.abs(model.data["/invariants/translational_coupling"]).max() < 1e-10
    assert np.abs(model.data["/invariants/rotational_coupling"]).max() < 1e-10


def test_ours_and_exudyn_agree_on_the_hinged_panel(bench, model):
    exu = pytest.importorskip("exudyn")
    pytest.importorskip("exudyn.FEM")
    ours = bench.run_ours(model, 1, DT, T_END)
    theirs = bench.ExudynChain(exu, model, 1).run(DT, T_END)
    assert ours["t"].shape == theirs["t"].shape and np.allclose(ours["t"], theirs["t"])
    assert ours["angles"][-1, 0] > 0.1                                   # it fell (about 0.2 rad at 0.2 s)
    d = bench.compare(theirs, ours)
    assert d["angle"] < 1e-7, d
    assert d["corner"] < 5e-8, d
    assert d["peak"] > 1e-4, d                                           # the panel deforms: not vacuous


def test_ours_and_exudyn_agree_on_the_fe_panel(bench):
    """The same check on the FE panel of bench/cases/fe_panel.toml (P2 tets, 13.7k DOFs, 93-node Exudyn markers
    with the file's area weights), when `bench_exudyn.py --panel fe` has cached its reduction in
    out/bench-exudyn/cache (the default suite does not reduce it). Measured over 0.2 s at Δt = 1e-3 s: ~1e-8 rad
    and ~1e-8 m apart, each code's Δt error ~1e-5 rad."""
    exu = pytest.importorskip("exudyn")
    pytest.importorskip("exudyn.FEM")
    h5, npz = bench.fe_panel_paths()
    if not (os.path.exists(h5) and os.path.exists(npz)):
        pytest.skip(f"no cached FE panel ({h5}): run bench/bench_exudyn.py --panel fe --quick once")
    model = bench.FEPanelModel(5, h5, npz)
    assert model.faces["edge0"].size == model.faces["edge1"].size == 93
    assert abs(model.weights["edge0"].sum() - 1.0) < 1e-12
    ours = bench.run_ours(model, 1, DT, T_END)
    theirs = bench.ExudynChain(exu, model, 1).run(DT, T_END)
    assert np.allclose(ours["t"], theirs["t"])
    assert abs(ours["angles"][-1, 0]) > 0.1                              # it fell
    d = bench.compare(theirs, ours)
    assert d["angle"] < 1e-7, d
    assert d["corner"] < 5e-8, d
    assert d["peak"] > 1e-4, d
