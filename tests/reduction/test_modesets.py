"""Mode sets: eigenmodes in their frames, orthogonalisation, deselection, quality measures, MPI.

Bodies: steel bars of rectangular section (tests/reduction/bodies.py; no double
modes, so mode shapes are unique up to sign). Independent references: closed forms
(box mass and inertia, Euler–Bernoulli effective masses, the single-DOF oscillator)
and dense scipy solutions of the same discrete problems on a 1,575-DOF bar.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg
from petsc4py import PETSc

from meshes.errors import ConvergenceError, InputError
from reduction.deselection import deselect_by_contribution, deselect_by_frequency, modal_contribution
from reduction.eigenmodes import eigenmodes, rigid_body_modes
from reduction.frm import frequency_response_modes
from reduction.modeset import ModeSet
from reduction.orthogonalise import orthogonalise
from reduction.quality import effective_mass, frequency_errors, mac, rigid_mass_matrix
from reduction.static_modes import static_modes
from reduction.unit_loads import unit_loads
from reference.interfaces import LOAD_COMPONENTS
from tests.conftest import run_python
from tests.reduction.bodies import bar

RHO = 7850.0


@pytest.fixture(scope="module")
def body():
    return bar()


@pytest.fixture(scope="module")
def tiny():
    """1,575 DOFs: small enough for dense reference solutions."""
    b = bar(size=0.03, length=0.3)
    Kd = b.K.convert("dense", PETSc.Mat()).getDenseArray().copy()   # a dense copy; K stays AIJ
    Md = b.M.convert("dense", PETSc.Mat()).getDenseArray().copy()
    return b, Kd, Md


def _vecs_from_columns(template, A):
    out = []
    for j in range(A.shape[1]):
        v = template.duplicate()
        v.setArray(A[:, j])
        out.append(v)
    return out


def test_rigid_modes_are_the_box_mass_and_inertia(body):
    """Consistent mass integrates ρ x x exactly on affine Q2 hexahedra: round-off agreement."""
    rig = rigid_body_modes(body.M, body.coords, K=body.K)
    w, h, L = body.width, body.height, body.length
    m = RHO * w * h * L
    p = rig.provenance
    assert p["mass"] == pytest.approx(m, rel=1e-12)
    assert np.allclose(p["centre_of_mass"], [w / 2, h / 2, L / 2], rtol=0, atol=1e-12)
    box = sorted(m / 12 * np.array([h**2 + L**2, w**2 + L**2, w**2 + h**2]))
    assert np.allclose(p["principal_moments"], box, rtol=1e-11)
    assert np.abs(rig.project(body.M) - np.eye(6)).max() < 1e-12


def test_buckens_modes_are_mean_axis_and_match_a_dense_solution(body, tiny):
    em = eigenmodes(body.K, body.M, 6, free=True, coords=body.coords, rigid=True)
    assert em.kinds[:6] == ("rigid",) * 6 and em.kinds[6:] == ("eigen",) * 6
    G = em.project(body.M)
    # Mean-axis (Buckens) conditions Rᵀ M φ = 0 and M-orthonormality, to round-off.
    assert np.abs(G[:6, 6:]).max() < 1e-12
    assert np.abs(G - np.eye(12)).max() < 1e-10
    b, Kd, Md = tiny
    small = eigenmodes(b.K, b.M, 6, free=True, coords=b.coords)
    ref = scipy.linalg.eigh(Kd, Md, eigvals_only=True, subset_by_index=[0, 11])[6:]
    # eigen tolerance 1e-10 on the residual: eigenvalues to ~1e-12; 1e-9 leaves room for the dense solver
    assert np.abs(frequency_errors(small.frequencies_hz, np.sqrt(ref) / (2 * math.pi))).max() < 1e-9


def test_clamped_interface_frame_is_the_exact_constrained_problem(tiny):
    """Second method: the null-space basis Z of Cᵀ, dense eigh(ZᵀKZ, ZᵀMZ)."""
    b, Kd, Md = tiny
    C = b.interfaces["end0"].columns
    em = eigenmodes(b.K, b.M, 5, free=True, coords=b.coords, frame="clamped", constraints=C)
    Cd = np.column_stack([c.getArray(readonly=True) for c in C])
    Z = scipy.linalg.null_space(Cd.T)
    lam, X = scipy.linalg.eigh(Z.T @ Kd @ Z, Z.T @ Md @ Z, subset_by_index=[0, 4])
    errs = frequency_errors(em.frequencies_hz, np.sqrt(lam) / (2 * math.pi))
    print("clamped-frame frequencies", em.frequencies_hz, "errors", errs)
    assert np.abs(errs).max() < 1e-8
    ref = ModeSet(_vecs_from_columns(b.K.createVecRight(), Z @ X), ("eigen",) * 5, np.zeros(5), tuple("abcde"))
    assert np.allclose(np.diag(mac(em, ref, b.M)), 1.0, atol=1e-8)
    for v in em.vectors:
        assert np.abs(b.interfaces["end0"].motion(v)).max() < 1e-10 * v.norm()


def test_orthogonalise_gives_an_orthonormal_diagonal_set_and_drops_a_duplicate(body):
    em = eigenmodes(body.K, body.M, 8, free=True, coords=body.coords, rigid=True)
    loads = unit_loads(body.interfaces, LOAD_COMPONENTS)
    dup = [("end1.Fz again", loads[8][1].copy())]          # deliberately duplicated load vector
    fr = frequency_response_modes(body.K, body.M, loads + dup, free=True, first_hz=em.frequencies_hz[6])
    ms, dropped = orthogonalise(em.concat(fr), body.K, body.M)
    assert len(ms) == 6 + 8 + 12
    assert [d.generator for d in dropped] == [fr.generators[-1]]
    assert "linearly dependent" in dropped[0].reason and dropped[0].value < 1e-8
    # Independent measurement (ModeSet.project, not orthogonalise's own check).
    G, H = ms.project(body.M), ms.project(body.K)
    m_err = np.abs(G - np.eye(len(ms))).max()
    k_err = np.abs(H - np.diag(np.diag(H))).max() / np.abs(H).max()
    print(f"max |ΦᵀMΦ − I| = {m_err:.1e}, max offdiag ΦᵀKΦ / max = {k_err:.1e}")
    assert m_err < 1e-10 and k_err < 1e-10
    # Each vector's frequency is its Rayleigh quotient; eigenmodes keep theirs (eq. 32 ordering).
    w = 2 * math.pi * ms.frequencies_hz
    assert np.allclose(np.diag(H)[6:], w[6:] ** 2, rtol=1e-10)
    assert ms.kinds == em.kinds + ("frm",) * 12
    assert np.allclose(ms.frequencies_hz[6:14], em.frequencies_hz[6:], rtol=1e-10)
    assert np.allclose(np.diag(mac(ms.subset(range(6, 14)), em.subset(range(6, 14)), body.M)), 1.0, atol=1e-10)
    assert np.all(np.diff(ms.frequencies_hz[14:]) > 0)


def test_static_modes_of_supported_components_are_dropped_as_zero(body):
    C = body.interfaces["end0"].columns
    st = static_modes(body.K, unit_loads(body.interfaces, LOAD_COMPONENTS), constraints=C)
    em = eigenmodes(body.K, body.M, 3, free=False, constraints=C)
    ms, dropped = orthogonalise(em.concat(st), body.K, body.M)
    # Loads on the held interface go straight into the support: six zero static modes.
    assert sorted(d.generator for d in dropped) == sorted(f"static end0.{c}" for c in LOAD_COMPONENTS)
    assert all("zero vector" in d.reason for d in dropped)
    assert len(ms) == 3 + 6


def test_modal_contribution_is_the_oscillator_amplitude():
    """Second method: |1/(ω̄² − ω_a² + 2iDω̄ω_a)| of the complex single-DOF response, times ω_a²."""
    fa, D = 50.0, 0.05
    f = np.array([10.0, 49.0, 50.0, 100.0, 300.0, 3000.0])
    w, wa = 2 * math.pi * f, 2 * math.pi * fa
    ref = wa**2 * np.abs(1.0 / (w**2 - wa**2 + 2j * D * w * wa))
    assert np.allclose(modal_contribution(f, fa, D), ref, rtol=1e-14)
    # ω̄ = 6 ω_a: c = 1/35 (η⁻² − 1 = 35) up to the damping term — the paper's ω_max = 6 ω_a.
    assert modal_contribution([300.0], 50.0, 0.0)[0] == pytest.approx(1 / 35, rel=1e-14)


def _synthetic(freqs, kinds):
    vecs = [PETSc.Vec().createSeq(3) for _ in freqs]
    return ModeSet(vecs, kinds, np.array(freqs, float), tuple(f"{k} {i}" for i, k in enumerate(kinds)), "mass")


def test_deselection_by_frequency_and_contribution():
    ms = _synthetic([0.0, 40.0, 90.0, 120.0, 250.0, 310.0, 900.0],
                    ("rigid", "eigen", "eigen", "frm", "frm", "frm", "frm"))
    kept, dropped = deselect_by_frequency(ms, 300.0)
    assert kept.generators == ms.generators[:5]
    assert [d.generator for d in dropped] == ["frm 5", "frm 6"] and "above" in dropped[0].reason
    assert dropped[1].value == 900.0
    kept, dropped = deselect_by_contribution(ms, 50.0, min_contribution=0.03)
    c = modal_contribution(ms.frequencies_hz, 50.0)
    assert [d.generator for d in dropped] == [g for g, k, x in zip(ms.generators, ms.kinds, c)
                                             if k == "frm" and x < 0.03] == ["frm 5", "frm 6"]
    with pytest.raises(InputError, match="orthogonalise"):
        deselect_by_frequency(_synthetic([np.nan], ("frm",)), 100.0)
    with pytest.raises(InputError, match="f_max_hz"):
        deselect_by_frequency(ms, -1.0)


def test_effective_mass_of_a_cantilever_against_euler_bernoulli():
    """Clamped-free beam: the bending modes carry 61.31 %, 18.83 %, 6.47 % of the mass (closed form
    m_eff,n/m = 4/(β_nL)² · σ-terms; Blevins). Bar 1 m, 40 x 50 mm (L/h = 20..25): shear and rotary
    inertia and the interface clamp (a held rigid fit, patch deformable) shift these by < 1 %."""
    b = bar(size=0.02, length=1.0, width=0.04, height=0.05)
    C, p = b.interfaces["end0"].columns, b.interfaces["end0"].point
    em = eigenmodes(b.K, b.M, 6, free=False, constraints=C)
    frac = effective_mass(em, b.M, b.coords, p)[:, :3] / (RHO * 0.04 * 0.05 * 1.0)
    bend = np.sort(frac[:, :2].max(axis=1))[::-1]           # each mode bends in x or y
    print("effective mass fractions", np.round(frac, 4))
    assert np.allclose(bend[0::2], [0.6131, 0.1883, 0.0647], rtol=0.015), bend
    assert np.allclose(bend[1::2], [0.6131, 0.1883, 0.0647], rtol=0.015), bend


def test_effective_masses_of_all_modes_sum_to_the_mass_less_the_support_share():
    """All N − 6 modes (dense): Σ_k m_eff,kd = r_dᵀMr_d − [(CᵀM⁻¹C)⁻¹]_dd exactly (module doc of quality)."""
    b = bar(size=0.03, length=0.15)                  # 825 DOFs: all modes, densely
    Kd = b.K.convert("dense", PETSc.Mat()).getDenseArray().copy()
    Md = b.M.convert("dense", PETSc.Mat()).getDenseArray().copy()
    C, p = b.interfaces["end0"].columns, b.interfaces["end0"].point
    Cd = np.column_stack([c.getArray(readonly=True) for c in C])
    Z = scipy.linalg.null_space(Cd.T)
    _, X = scipy.linalg.eigh(Z.T @ Kd @ Z, Z.T @ Md @ Z)
    Phi = Z @ X
    ms = ModeSet(_vecs_from_columns(b.K.createVecRight(), Phi), ("eigen",) * Phi.shape[1],
                 np.zeros(Phi.shape[1]), tuple(map(str, range(Phi.shape[1]))), "mass")
    total = np.diag(rigid_mass_matrix(b.M, b.coords, p))
    assert total[:3] == pytest.approx(RHO * b.width * b.height * b.length, rel=1e-12)
    share = np.diag(np.linalg.inv(Cd.T @ np.linalg.solve(Md, Cd)))
    sums = effective_mass(ms, b.M, b.coords, p).sum(axis=0)
    assert np.allclose(sums, total - share, rtol=1e-10)
    cumulative = np.cumsum(effective_mass(ms, b.M, b.coords, p)[:, 0])
    assert np.all(np.diff(cumulative) >= 0)
    print("support patch share of the mass (→ 0 with refinement):", share / total)


def test_bad_input(body):
    with pytest.raises(InputError, match="frame"):
        eigenmodes(body.K, body.M, 2, free=True, coords=body.coords, frame="tangent")
    with pytest.raises(InputError, match="constraints"):
        eigenmodes(body.K, body.M, 2, free=True, coords=body.coords, frame="clamped")
    with pytest.raises(InputError, match="coords"):
        eigenmodes(body.K, body.M, 2, free=True)
    with pytest.raises(InputError, match="coords"):
        eigenmodes(body.K, body.M, 2, free=True, coords=body.coords[:5])


def test_non_convergence_names_the_converged_pairs(body):
    for kw in ({"free": True, "coords": body.coords},
               {"free": False, "constraints": body.interfaces["end0"].columns}):
        with pytest.raises(ConvergenceError, match=r"of 40 pairs"):
            eigenmodes(body.K, body.M, 40, options={"eps_max_it": 1, "eps_ncv": 41}, **kw)


MPI_SNIPPET = r"""
import json, numpy as np
from mpi4py import MPI
from tests.reduction.bodies import bar
from reduction.eigenmodes import eigenmodes
from reduction.frm import frequency_response_modes
from reduction.orthogonalise import orthogonalise
from reduction.unit_loads import unit_loads
b = bar()
em = eigenmodes(b.K, b.M, 6, free=True, coords=b.coords, rigid=True)
fr = frequency_response_modes(b.K, b.M, unit_loads(b.interfaces), free=True, first_hz=em.frequencies_hz[6])
ms, dropped = orthogonalise(em.concat(fr), b.K, b.M)
cl = eigenmodes(b.K, b.M, 4, free=True, coords=b.coords, frame="clamped", constraints=b.interfaces["end0"].columns)
ir = frequency_response_modes(b.K, b.M, unit_loads(b.interfaces), free=True, omega0=0.0, coords=b.coords)
ms_ir, _ = orthogonalise(em.concat(ir), b.K, b.M)
out = {"f": ms.frequencies_hz.tolist(), "f_clamped": cl.frequencies_hz.tolist(), "f_ir": ms_ir.frequencies_hz.tolist(),
       "B": [b.interfaces["end1"].motion(v).tolist() for v in ms.vectors],
       "B_clamped": [b.interfaces["end1"].motion(v).tolist() for v in cl.vectors]}
if MPI.COMM_WORLD.rank == 0:
    print("JSON" + json.dumps(out))
"""


def _run(ranks):
    out = run_python(MPI_SNIPPET, ranks=ranks).stdout
    return json.loads(next(line for line in out.splitlines() if line.startswith("JSON"))[4:])


def _same_up_to_sign(a, b, tol):
    a, b = np.asarray(a), np.asarray(b)
    for x, y in zip(a, b):
        s = 1.0 if x @ y >= 0 else -1.0
        assert np.abs(x - s * y).max() <= tol * np.abs(x).max(), (x, y)


@pytest.mark.mpi
def test_two_ranks_give_the_serial_mode_sets():
    one, two = _run(1), _run(2)
    for key in ("f", "f_clamped", "f_ir"):
        f1, f2 = np.array(one[key]), np.array(two[key])
        el = f1 > 0                                   # rigid modes: 0 on both
        assert np.all(f2[~el] == 0)
        rel = np.abs(f2[el] / f1[el] - 1)
        print(key, "max relative difference", rel.max())
        assert rel.max() < 1e-8, (key, rel)
    # Interface values Bᵀφ: same up to sign. Modes are accurate to ~(eigen residual)/(gap) ~ 1e-9 here.
    _same_up_to_sign(one["B"], two["B"], 1e-7)
    _same_up_to_sign(one["B_clamped"], two["B_clamped"], 1e-7)
