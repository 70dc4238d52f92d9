"""Unit geometric stiffness matrices: inertia relief, linearity, superposition, storage, 2 ranks.

Bodies: the 20 × 20 mm × 1 m steel bar (E = 210 GPa, ν = 0, ρ = 7850,
Q2 hexahedra of 20 mm), free (inertia relief) or clamped at end0.
Independent references for the free bar (rod theory, exact for ν = 0 under
axial loads):

* a force F along the axis at end1: the rigid acceleration F/m is balanced
  by the inertia −ρA F/m per length, N(z) = F z/L, elongation
  ∫ N/(EA) dz = F L/(2EA);
* spin ω about x through the origin (a corner of the end0 face): after
  relief the rod spins about its centre of mass, N(ζ) = ρAω²((L/2)² − ζ²)/2,
  elongation ρω²L³/(12E).

With ν = 0 both axial fields depend on z only, Lagrange elements are nodally
exact for such rod problems (the quadratic u_z of the pulled rod is even in
the Q2 space), and the end patches' mean displacements give the elongation:
1e-6 leaves room for the lateral fields and round-off (measured: 1e-12).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.sparse as sp
from mpi4py import MPI

from reference import unit_geometric_stiffness as ugs
from reference.analyses.buckling import count_below
from reference.case import parse_case
from reference.geometric_stiffness import GeometricStiffness
from reference.model import build_model
from tests.conftest import run_python

E, RHO, H, L = 210e9, 7850.0, 0.02, 1.0
A = H * H
EI = E * H**4 / 12

RAW = {
    "mesh": {"builder": "bar", "params": {"length": L, "width": H, "height": H}, "size": 0.02, "hex": True},
    "materials": {"steel": "E=210e9,nu=0,rho=7850"},
    "interfaces": {"root": {"surface": "end0"}, "tip": {"surface": "end1"}},
    "analysis": {"type": "linear_static"},
}


def _model(supported: bool):
    raw = json.loads(json.dumps(RAW))
    if supported:
        raw["supports"] = [{"interface": "root", "kind": "dirichlet"}]
    return build_model(parse_case(raw, source="bar case"), MPI.COMM_WORLD, allow_free=not supported)


@pytest.fixture(scope="module")
def free():
    model = _model(supported=False)
    solver = ugs.UnitLoadSolver(model)
    yield model, solver
    solver.destroy()


@pytest.fixture(scope="module")
def clamped():
    return _model(supported=True)


def _rel(a, b) -> float:
    """‖a − b‖_F / ‖b‖_F of two PETSc matrices."""
    d = a.duplicate(copy=True)
    d.axpy(-1.0, b)
    return d.norm() / b.norm()


def test_relieved_loads_are_self_equilibrated(free):
    """Rᵀ f_IR = 0: zero resultant force and moment about the origin, for every unit case."""
    model, solver = free
    for case in ugs.interface_loads(model) + ugs.inertia_loads():
        f = solver.load_vector(case)
        raw = np.abs(solver.resultant(f)).max()
        res = np.abs(solver.resultant(solver.relieved(f))).max()
        # Round-off of sums over ~2700 entries of size ≤ the load: 1e-12 of the unrelieved resultant.
        assert res <= 1e-12 * max(raw, f.norm()), (case.name, res, raw)


def test_free_rod_elongations_match_rod_theory(free):
    model, solver = free
    for name, expected in (("tip.Fz", L / (2 * E * A)), ("omega_xx", RHO * L**3 / (12 * E))):
        u = solver.displacement(solver.load_vector(ugs.unit_load(model, name)))
        mo = model.interface_motions(u)
        du = mo["tip"]["u"][2] - mo["root"]["u"][2]
        assert du == pytest.approx(expected, rel=1e-6), name


def test_rigid_accelerations_relieve_to_nothing(free):
    """−ρa₀ and −ρ α × x are rigid-body inertia (in range MR): K̂ of a_* and alpha_* is round-off."""
    model, _ = free
    mats = ugs.unit_geometric_stiffness(model, ["a_x", "a_z", "alpha_y", "omega_yy", "tip.Fz"])
    ref = mats["tip.Fz"].norm()
    for name in ("a_x", "a_z", "alpha_y"):
        assert mats[name].norm() < 1e-10 * ref, (name, mats[name].norm())
    assert mats["omega_yy"].norm() > 1e-3 * ref  # spin keeps its centrifugal stress


def test_linear_in_the_load_and_superposition(clamped):
    """K_geo(2 e_Fx) = 2 K̂_Fx; K_geo of a combined load = Σ L_j K̂_j (supported body, Dirichlet clamp)."""
    names = ["tip.Fx", "tip.Mz", "tip.Fz", "a_y", "omega_zz", "alpha_x"]
    mats = ugs.unit_geometric_stiffness(clamped, names)
    solver = ugs.UnitLoadSolver(clamped)
    kgeo = GeometricStiffness(clamped.eb, clamped.dirichlet)
    try:
        f2 = solver.load_vector(ugs.unit_load(clamped, "tip.Fx"), scale=2.0)
        u2 = solver.displacement(f2)
        assert _rel(kgeo.assemble(u2), ugs.combine(mats, {"tip.Fx": 2.0})) < 1e-12
        loads = {"tip.Fx": 30.0, "tip.Mz": -4.0, "tip.Fz": 1000.0, "a_y": 9.81, "omega_zz": 2.5, "alpha_x": 0.3}
        f = solver.load_vector(ugs.unit_load(clamped, "tip.Fx"), 0.0)
        for name, value in loads.items():
            f.axpy(1.0, solver.load_vector(ugs.unit_load(clamped, name), value))
        direct = kgeo.assemble(solver.displacement(f))
        # Exact in exact arithmetic; each solve carries ~eps·κ(K) of its own (large) state, and the sum's
        # terms differ by 1e3 in size: measured 1.8e-12, bound 1e-10.
        assert _rel(direct, ugs.combine(mats, loads)) < 1e-10
    finally:
        solver.destroy()
    # K̂ is symmetric (σ₀ : ∇uᵀ∇v with σ₀ symmetric).
    Kt = mats["tip.Fx"].duplicate(copy=True)
    Kt.transpose()
    assert _rel(Kt, mats["tip.Fx"]) < 1e-13


def test_unit_matrix_carries_the_euler_load(clamped):
    """K + λ K̂_tip.Fz turns singular at λ = −P_cr (a unit Fz is tension): the Sturm count jumps by 2."""
    mats = ugs.unit_geometric_stiffness(clamped, ["tip.Fz"])
    p_cr = math.pi**2 * EI / (4 * L**2) / (1 + math.pi**2 * EI / (4 * L**2) / (5 / 6 * E / 2 * A))
    Kg = mats["tip.Fz"]
    # Engesser value ±0.1 % (test_buckling.py derives that band).
    assert count_below(clamped.K, Kg, [], -p_cr * 0.999) == 0
    assert count_below(clamped.K, Kg, [], -p_cr * 1.001) == 2


def test_save_and_load_round_trip(clamped, tmp_path):
    names = ["tip.Fy", "omega_xy"]
    mats = ugs.unit_geometric_stiffness(clamped, names)
    path = str(tmp_path / "kgeo.h5")
    ugs.save_unit_geometric_stiffness(path, clamped, mats)
    back = ugs.load_unit_geometric_stiffness(path)
    assert set(back.matrices) == set(names) and back.attrs["support"] == "supported"
    assert back.dof_coordinates.shape == (clamped.n_dofs // 3, 3)
    assert back.cases["omega_xy"].unit == "rad^2/s^2" and back.cases["tip.Fy"].component == 1
    for name in names:
        again = ugs.to_petsc(back.matrices[name], mats[name])
        assert _rel(again, mats[name]) == 0.0
    assert np.array_equal(ugs.dof_permutation(back.dof_coordinates, clamped), np.arange(clamped.n_dofs // 3))


def test_bad_case_name_is_named(clamped):
    with pytest.raises(ValueError, match="'tip.Fw' is unknown.*tip.*omega_xy"):
        ugs.unit_load(clamped, "tip.Fw")
    with pytest.raises(ValueError, match="inertia relief is for a free body"):
        ugs.UnitLoadSolver(clamped, free=True)


_TWO_RANKS = """
import json
from mpi4py import MPI
from reference.case import parse_case
from reference.model import build_model
from reference import unit_geometric_stiffness as ugs
raw = json.loads({raw!r})
model = build_model(parse_case(raw, source="bar case"), MPI.COMM_WORLD, allow_free=True)
mats = ugs.unit_geometric_stiffness(model, ["tip.Fz", "omega_xx", "tip.My"])
ugs.save_unit_geometric_stiffness({path!r}, model, mats)
"""


@pytest.mark.mpi
def test_two_ranks_give_the_serial_matrices(free, tmp_path):
    """Free body (inertia relief) on 2 ranks; compared node by node through /dof_coordinates."""
    model, _ = free
    path2 = str(tmp_path / "two.h5")
    run_python(_TWO_RANKS.format(raw=json.dumps(RAW), path=path2), ranks=2)
    two = ugs.load_unit_geometric_stiffness(path2)
    assert two.attrs["ranks"] == 2 and two.attrs["support"] == "inertia_relief"
    mats = ugs.unit_geometric_stiffness(model, list(two.matrices))
    perm = ugs.dof_permutation(two.dof_coordinates, model)          # serial node i -> file node perm[i]
    dofs = (3 * perm[:, None] + np.arange(3)).reshape(-1)
    for name, K2 in two.matrices.items():
        indptr, indices, data = mats[name].getValuesCSR()
        S1 = sp.csr_matrix((data, indices, indptr), shape=K2.shape)
        S2 = K2[dofs][:, dofs]
        # Two direct solves and assemblies of the same problem: round-off (~1e-12) of the stress.
        assert abs(S1 - S2).max() <= 1e-9 * abs(S1).max(), name
