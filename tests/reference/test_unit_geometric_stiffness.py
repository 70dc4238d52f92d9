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

With ν = 0 the discrete problem splits exactly into rod problems: the axial
u_z(z) and, for the spin, a lateral u_y(y) across the section (the relieved
centrifugal force ρω²(y − y_c) e_y), which no shear couples to u_z. Lagrange
elements are nodally exact for a 1-D rod with a consistently integrated load
(its Green's function is piecewise linear), so the end patches' mean u_z, and
their difference, are the closed form in exact arithmetic: what is left is
round-off, bounded in the test from the rod's conditioning.

Round-off tolerances use tests/tolerances.py with κ computed from the small
(2727-DOF) stiffness matrices (tests/reference/conditioning.py).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from reference import unit_geometric_stiffness as ugs
from reference.analyses.buckling import count_below
from reference.case import parse_case
from reference.geometric_stiffness import GeometricStiffness
from reference.model import build_model
from tests.conftest import run_python
from tests.reference.conditioning import BOTH_ENDS, computed_kappa
from tests.tolerances import SAFETY, cond, gamma, solve_bound, sum_bound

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


@pytest.fixture(scope="module")
def kappa_free(free):
    """κ of K + γCCᵀ, the free bar held by its 3-2-1 support (computed 5.4e7; closed form 5.6e7)."""
    return computed_kappa(free[1].system.A)


@pytest.fixture(scope="module")
def kappa_clamped(clamped):
    """κ of the clamped bar's K on its free DOFs (computed 4.3e8; closed form 4.4e8)."""
    return computed_kappa(clamped.K)


def _rel(a, b) -> float:
    """‖a − b‖_F / ‖b‖_F of two PETSc matrices."""
    d = a.duplicate(copy=True)
    d.axpy(-1.0, b)
    return d.norm() / b.norm()


@pytest.mark.roundoff
def test_relieved_loads_are_self_equilibrated(free):
    """Rᵀ f_IR = 0: zero resultant force and moment about the origin, for every unit case."""
    model, solver = free
    R = np.array([r.getArray() for r in solver.R])          # 6 × n (serial)
    MR = np.array([v.getArray() for v in solver.MR])
    n = R.shape[1]
    for case in ugs.interface_loads(model) + ugs.inertia_loads():
        f = solver.load_vector(case)
        raw = solver.resultant(f)
        res = np.abs(solver.resultant(solver.relieved(f)))
        # Exact in exact arithmetic: Rᵀ(f − MR c) = Rᵀf − (RᵀMR) c = 0 with c = (RᵀMR)⁻¹Rᵀf, RᵀMR formed
        # from the same MR. Round-off, two parts:
        # * three sums of n terms — the axpys forming f − MR c, the dots of Rᵀ with it, and the residual
        #   of RᵀMR c (its entries are sums of |r||MR|) — each within γ_n·Σ_i |R_ji| (|f_i| + Σ_k |c_k||MR_ki|)
        #   (Higham §3.1); 3 of those bound every order of summation;
        # * the error δc of the 6 × 6 solve for c, normwise ‖δc‖∞ ≤ (1e3 ε)·κ(RᵀMR)·‖c‖∞ (Higham §7.1), which
        #   reaches component j as Σ_k |RᵀMR|_jk |δc_k|. It is what a component whose own scale is ~0 sees:
        #   under OpenBLAS's Nehalem kernel with 2 threads the a_y case's z resultant was 4e-32 against a
        #   per-component γ_n bound of 3e-42, the other components' round-off mixed in by the solve.
        # Together ~1e-12 of the load's own scale, while a relief with the wrong M or R leaves O(|Rᵀf|).
        c = np.linalg.solve(solver.RtMR, R @ f.getArray())
        scale = np.abs(R) @ (np.abs(f.getArray()) + np.abs(c) @ np.abs(MR))
        dc = solve_bound(cond(solver.RtMR), np.abs(c).max())
        bound = 3 * sum_bound(n, scale) + np.abs(solver.RtMR) @ np.full(6, dc)
        assert np.all(res <= bound), (case.name, res, bound, raw)


@pytest.mark.roundoff
def test_free_rod_elongations_match_rod_theory(free):
    model, solver = free
    n_nodes = model.n_dofs // 3
    # The elongation ℓᵀu is a linear functional of a solve (K + δK)û = g, ‖δK‖ ≤ β‖K‖: its error
    # ℓᵀK⁻¹δKû = wᵀδKû, w = K⁻¹ℓ, is at most β‖K‖‖w‖‖û‖. Both w and u are axial rod fields, so
    # relative to ℓᵀu = wᵀKu that is β·κ_ax with κ_ax = ‖K‖‖u‖²/uᵀKu = ‖K‖ / (Rayleigh quotient of the
    # axial field): for u_z ∝ z − L/2 at N nodes, uᵀKu = EA L, Σ u² = N L²/12, so κ_ax = ‖K‖ N L/(12 EA)
    # = 2.7e4 with ‖K‖∞ ≥ ‖K‖₂ — the (L/h')² of a 1-D rod, not the bending κ (5.4e7), which the axial
    # functional never sees. SAFETY for the other axial shapes (the spin's parabola): bound 6e-8, against
    # a discrepancy of O(1) for a wrong relief or load (seen: 2e-12, i.e. ε·κ_ax).
    kappa_ax = solver.system.A.norm(PETSc.NormType.NORM_INFINITY) * n_nodes * L / (12 * E * A)
    rel = solve_bound(kappa_ax, safety=SAFETY)
    for name, expected in (("tip.Fz", L / (2 * E * A)), ("omega_xx", RHO * L**3 / (12 * E))):
        u = solver.displacement(solver.load_vector(ugs.unit_load(model, name)))
        mo = model.interface_motions(u)
        du = mo["tip"]["u"][2] - mo["root"]["u"][2]
        assert du == pytest.approx(expected, rel=rel), name


@pytest.mark.roundoff
def test_rigid_accelerations_relieve_to_nothing(free):
    """−ρa₀ and −ρ α × x are rigid-body inertia (in range MR): K̂ of a_* and alpha_* is round-off."""
    model, solver = free
    mats = ugs.unit_geometric_stiffness(model, ["a_x", "a_z", "alpha_y", "omega_yy", "tip.Fz"])
    ref = mats["tip.Fz"].norm()
    R = np.array([r.getArray() for r in solver.R])
    MR = np.array([v.getArray() for v in solver.MR])
    n_nodes = model.n_dofs // 3
    # The softest load direction: the bending mode of the 3-2-1-held bar, λ_min = EIπ⁴/(N L³) = 300
    # (module conditioning.py; computed 301).
    lam_min = EI * BOTH_ENDS**4 / (n_nodes * L**3)
    for name in ("a_x", "a_z", "alpha_y"):
        f = solver.load_vector(ugs.unit_load(model, name))
        fa = f.getArray()
        c = np.linalg.solve(solver.RtMR, R @ fa)
        # f = M r exactly in exact arithmetic (the load's quadrature is exact), so the relieved load is the
        # round-off of f − MR c and of M r itself: componentwise ≤ 3γ_n (|f| + Σ_k |c_k||MR_k|).
        dg = 3 * gamma(model.n_dofs) * np.linalg.norm(np.abs(fa) + np.abs(c) @ np.abs(MR))
        # K̂ scales with the stress, whose L2 norm is √(2E·energy): a load δg has energy ≤ ‖δg‖²/(2λ_min),
        # the unit tip pull (relieved, N = F z/L) F²L/(6EA). So ‖K̂(δg)‖/‖K̂(tip.Fz)‖ ≤ ‖δg‖√(3EA/(Lλ_min))/F;
        # SAFETY for the ratio of K̂'s Frobenius norm to the stress norm between the two stress shapes.
        # ~3e-9 relative: a load that were not rigid inertia (a quadrature or mass mismatch of 1e-8 of
        # its 3 N) gives ≳1e-6, and the spin below keeps 0.5.
        bound = SAFETY * dg * math.sqrt(3 * E * A / (L * lam_min)) / 1.0   # / F, F = 1 N
        assert mats[name].norm() <= bound * ref, (name, mats[name].norm() / ref, bound)
    assert mats["omega_yy"].norm() > 1e-3 * ref  # spin keeps its centrifugal stress


@pytest.mark.roundoff
def test_linear_in_the_load_and_superposition(clamped, kappa_clamped):
    """K_geo(2 e_Fx) = 2 K̂_Fx; K_geo of a combined load = Σ L_j K̂_j (supported body, Dirichlet clamp)."""
    names = ["tip.Fx", "tip.Mz", "tip.Fz", "a_y", "omega_zz", "alpha_x"]
    mats = ugs.unit_geometric_stiffness(clamped, names)
    solver = ugs.UnitLoadSolver(clamped)
    kgeo = GeometricStiffness(clamped.eb, clamped.dirichlet)
    # A state from one factorisation of K: κ(K) bounds its relative error, β·κ per solve (Higham
    # Thm 7.2), κ = 4.3e8 for the clamped bar (its bending mode; fixture): 9.6e-5 per solve.
    per_solve = solve_bound(kappa_clamped)
    try:
        f1 = solver.load_vector(ugs.unit_load(clamped, "tip.Fx"))
        f2 = solver.load_vector(ugs.unit_load(clamped, "tip.Fx"), scale=2.0)
        K1, K2 = kgeo.assemble(solver.displacement(f1)), kgeo.assemble(solver.displacement(f2))
        # Linearity in the load, through one factorisation: f2 is exactly 2 f1, and multiplying every input
        # by 2 commutes with every rounding of the solve and of the (linear) stress and K_geo kernels, so
        # the identity is bitwise. A stress measure that were not linear in u (Green strain) would show
        # its O(strain) = 1e-8 here.
        assert _rel(K2, ugs.combine({"K1": K1}, {"K1": 2.0})) == 0.0
        # The unit matrix came from another factorisation of the same K: two solves' round-off.
        assert _rel(K1, mats["tip.Fx"]) <= 2 * per_solve
        loads = {"tip.Fx": 30.0, "tip.Mz": -4.0, "tip.Fz": 1000.0, "a_y": 9.81, "omega_zz": 50.0, "alpha_x": 3.0}
        f = solver.load_vector(ugs.unit_load(clamped, "tip.Fx"), 0.0)
        for name, value in loads.items():
            f.axpy(1.0, solver.load_vector(ugs.unit_load(clamped, name), value))
        direct = kgeo.assemble(solver.displacement(f))
        # Exact in exact arithmetic. Each term L_j K̂_j carries β·κ of its own size and the direct state
        # β·κ of its size; the 6-term matrix sum adds γ_6 of Σ|L_j|‖K̂_j‖:
        # bound = (β·κ + γ_6)·(1 + Σ_j share_j), share_j = |L_j|‖K̂_j‖/‖direct‖ (~3e-4). The loads
        # differ by 1e3 in size, yet each term's share is above 20× the bound, so a dropped or
        # mis-scaled term fails the test (asserted).
        shares = {name: abs(value) * mats[name].norm() / direct.norm() for name, value in loads.items()}
        bound = (per_solve + gamma(len(loads))) * (1 + sum(shares.values()))
        assert min(shares.values()) > 20 * bound, (shares, bound)
        assert _rel(direct, ugs.combine(mats, loads)) <= bound
    finally:
        solver.destroy()
    # K̂ is symmetric (σ₀ : ∇uᵀ∇v with σ₀ symmetric, exactly so in floating point: ε(u) = (∇u + ∇uᵀ)/2).
    # Entries (a, b) and (b, a) add the same n = 64 quadrature points × 9 stress components × ≤ 8 cells
    # = 4608 products in other orders: |K̂_ab − K̂_ba| ≤ 2γ_n Σ|terms| (2e-12 of Σ|terms|), SAFETY for the
    # cancellation of the terms within an entry (the stress changes sign across the section). An
    # unsymmetric form (σ₀ᵀ or ∇uᵀ∇v in the wrong order with an unsymmetric σ₀) is O(1).
    Kt = mats["tip.Fx"].duplicate(copy=True)
    Kt.transpose()
    assert _rel(Kt, mats["tip.Fx"]) <= 2 * SAFETY * gamma(64 * 9 * 8)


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
@pytest.mark.roundoff
def test_two_ranks_give_the_serial_matrices(free, kappa_free, tmp_path):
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
        # Two solves of the same problem in two partitions (different summation orders, and the 3-2-1
        # support may sit on other DOFs): each state is within β·κ of the exact one, κ = 5.4e7 of the
        # serial K + γCCᵀ (fixture). The stress, and with it each K̂ entry, is off by β·κ of max|S|
        # (the error lives in the smooth low modes); SAFETY for the 2-rank κ, which is not computed.
        # Bound 2.4e-4 of max|S| (seen: 1e-12, and 1.1e-9 on another EPYC/OpenBLAS); a DOF-map or
        # ghost-assembly error is O(1) of the entries it touches.
        bound = 2 * solve_bound(kappa_free, abs(S1).max(), safety=SAFETY)
        assert abs(S1 - S2).max() <= bound, (name, abs(S1 - S2).max(), bound)
