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
import scipy.sparse
from petsc4py import PETSc

from core.errors import ConvergenceError, InputError
from reduction.deselection import deselect_by_contribution, deselect_by_frequency, modal_contribution
from reduction.eigenmodes import eigenmodes, rigid_body_modes
from reduction.frm import frequency_response_modes
from reduction.modeset import ModeSet
from reduction.orthogonalise import orthogonalise
from reduction.quality import effective_mass, frequency_errors, mac, rigid_mass_matrix
from reduction.static_modes import static_modes
from reduction.unit_loads import unit_loads
from reference.components import LOAD_COMPONENTS
from tests.conftest import run_python
from tests.reduction.bodies import bar
from tests.reduction.scales import integral_bound, node_max, omega_max_sq, orthonormal_set_bounds, rigid_gram_bound
from tests.tolerances import BACKWARD, EPS, SAFETY, cond, eig_bound, gamma, solve_bound

RHO = 7850.0


@pytest.fixture(scope="module")
def body():
    return bar()


@pytest.fixture(scope="module")
def tiny():
    """1,575 DOFs: small enough for dense reference solutions."""
    b = bar(size=0.03, length=0.3)
    return b, _dense(b.K), _dense(b.M)


def _dense(A) -> np.ndarray:
    """A dense copy of the serial AIJ matrix A, from its CSR arrays (K and M stay AIJ).

    Not Mat.convert("dense"): under PETSc 3.22 (Debian 13) the converted matrix kept whatever the heap
    held where A has no entries (values of 1e5 beside M's 1e-2, depending on what ran before in the
    process), so the dense references were garbage in some test orders.
    """
    indptr, indices, data = A.getValuesCSR()
    return scipy.sparse.csr_matrix((data, indices, indptr), shape=A.getSize()).toarray()


@pytest.fixture(scope="module")
def tiny_norms(tiny):
    """(‖K‖_∞, ‖M‖_∞, λ_min(M)) of the dense tiny bar, for _dense_eig_error."""
    _, Kd, Md = tiny
    return (np.abs(Kd).sum(axis=1).max(), np.abs(Md).sum(axis=1).max(),
            scipy.linalg.eigh(Md, eigvals_only=True, subset_by_index=[0, 0])[0])


def _vecs_from_columns(template, A):
    out = []
    for j in range(A.shape[1]):
        v = template.duplicate()
        v.setArray(A[:, j])
        out.append(v)
    return out


@pytest.mark.roundoff
def test_rigid_modes_are_the_box_mass_and_inertia(body):
    """Consistent mass integrates ρ x x exactly on affine Q2 hexahedra: round-off agreement.

    Bounds: integral_bound (tests/reduction/scales.py) of each integral, ~5e-12 of m·|u|·|v| here;
    a lumped mass or a wrong centre is off by 1e-3 and more.
    """
    rig = rigid_body_modes(body.M, body.coords, K=body.K)
    w, h, L = body.width, body.height, body.length
    m = RHO * w * h * L
    p = rig.provenance
    M = body.M
    xmax = float(np.sqrt(w * w + h * h + L * L))            # |x| on the box [0, w] × [0, h] × [0, L]

    def b(u, v):
        return integral_bound(M, m, u, v)

    assert abs(p["mass"] - m) <= b(1, 1), (p["mass"] - m, b(1, 1))                         # tᵀMt
    assert np.allclose(p["centre_of_mass"], [w / 2, h / 2, L / 2], rtol=0, atol=2 * b(1, xmax) / m)  # Ŝ/m̂
    # Principal moments: J is the Gram of the rotations e_k × (x − ĉ); ĉ's error moves J only to second
    # order (the first moment about the centre of mass vanishes). The box's principal axes are e_x, e_y, e_z,
    # so moment k moves by the rounding of J_kk, an integral of (distance ρ_k from axis k)², plus
    # Σ_l E_kl²/|μ_k − μ_l| (E_kl = b(ρ_k, ρ_l)) and the 3×3 eigh's 10 ε‖J‖.
    box = m / 12 * np.array([h**2 + L**2, w**2 + L**2, w**2 + h**2])
    rho = np.sqrt(np.array([h**2 + L**2, w**2 + L**2, w**2 + h**2]) / 4)
    E = np.array([[b(rk, rl) for rl in rho] for rk in rho])
    second = np.array([sum(E[k, l] ** 2 / abs(box[k] - box[l]) for l in range(3) if l != k) for k in range(3)])
    bound = np.diag(E) + second + 10 * EPS * box.max()
    order = np.argsort(box)
    assert np.all(np.abs(np.asarray(p["principal_moments"]) - box[order]) <= bound[order]), \
        (np.asarray(p["principal_moments"]) / box[order] - 1, bound[order] / box[order])
    err = np.abs(rig.project(M) - np.eye(6))
    bound = rigid_gram_bound(M, body.coords, rig, m)
    assert np.all(err <= bound), (err / bound).max()


def _elastic_gram_bound(M, coords, rig, modes, mass):
    """Elementwise bound of |ΦᵀMΦ − I| of eigenmodes(..., rigid=True): rigid, Buckens and elastic blocks.

    Rigid block: scales.rigid_gram_bound. Rigid–elastic (Buckens, RᵀMφ = 0): eigenmodes() removes R from each
    solver vector once, φ = v − R(RᵀMv); what is left of r_kᵀMφ is the rounding of the coefficient, of the
    update (7 terms a DOF, less) and of this measurement: 3 b(max|r_k|, max|φ|) (b: integral_bound), ~1e-11
    as a cosine, where the solver alone leaves ~1e-7. Elastic block: SLEPc's M-orthogonalisation of its
    Krylov basis, the projection, the normalisation φᵀMφ = 1 and this measurement each round one
    ∫ρ φ_i·φ_j: SAFETY · b(max|φ_i|, max|φ_j|) for the chain.
    """
    n_r = len(rig)
    rmax = np.array([node_max(r) for r in rig.vectors])
    pmax = np.array([node_max(v) for v in modes.vectors[n_r:]])
    unit = integral_bound(M, mass, 1.0, 1.0, assembly=False)
    out = np.zeros((len(modes), len(modes)))
    out[:n_r, :n_r] = rigid_gram_bound(M, coords, rig, mass)
    out[:n_r, n_r:] = 3 * unit * np.outer(rmax, pmax)
    out[n_r:, :n_r] = out[:n_r, n_r:].T
    out[n_r:, n_r:] = SAFETY * unit * np.outer(pmax, pmax)
    return out


def _dense_eig_error(norms, lam):
    """Absolute round-off of the eigenvalues lam of the dense pencil (Kd, Md) by Cholesky + symmetric QR:
    BACKWARD·(‖K‖ + λ‖M‖)·‖M⁻¹‖ (Golub & Van Loan §8.7.2); norms = (‖K‖_∞, ‖M‖_∞, λ_min(M))."""
    k_inf, m_inf, m_min = norms
    return BACKWARD * (k_inf + np.asarray(lam) * m_inf) / m_min


@pytest.mark.roundoff
def test_buckens_modes_are_mean_axis_and_match_a_dense_solution(body, tiny, tiny_norms):
    em = eigenmodes(body.K, body.M, 6, free=True, coords=body.coords, rigid=True)
    assert em.kinds[:6] == ("rigid",) * 6 and em.kinds[6:] == ("eigen",) * 6
    G = em.project(body.M)
    # Mean-axis (Buckens) conditions Rᵀ M φ = 0 and M-orthonormality, to round-off (_elastic_gram_bound:
    # ~1e-11 of a cosine; without the projection RᵀMφ keeps the solver's ~1e-7).
    m = RHO * body.width * body.height * body.length
    bound = _elastic_gram_bound(body.M, body.coords, rigid_body_modes(body.M, body.coords), em, m)
    err = np.abs(G - np.eye(12))
    assert np.all(err[:6, 6:] <= bound[:6, 6:]), (err[:6, 6:] / bound[:6, 6:]).max()
    assert np.all(err <= bound), (err / bound).max()
    b, Kd, Md = tiny
    small = eigenmodes(b.K, b.M, 6, free=True, coords=b.coords)
    ref = scipy.linalg.eigh(Kd, Md, eigvals_only=True, subset_by_index=[0, 11])[6:]
    # Both are the eigenvalues of the same discrete pencil: SLEPc's within eig_bound(ω_max², λ) (its
    # residual tolerance 1e-10 enters squared), the dense solver's within _dense_eig_error; a frequency
    # carries half the eigenvalue's relative error. ~1e-7 for the lowest mode (ω_max²/λ ≈ 4e4 here),
    # where a missing mode, a wrong shift or a wrong M changes the frequencies by 1e-3 or more.
    rtol = 0.5 * (eig_bound(omega_max_sq(b.K, b.M), ref) + _dense_eig_error(tiny_norms, ref) / ref)
    errs = np.abs(frequency_errors(small.frequencies_hz, np.sqrt(ref) / (2 * math.pi)))
    assert np.all(errs <= rtol), (errs, rtol)


@pytest.mark.roundoff
def test_clamped_interface_frame_is_the_exact_constrained_problem(tiny, tiny_norms):
    """Second method: the null-space basis Z of Cᵀ, dense eigh(ZᵀKZ, ZᵀMZ)."""
    b, Kd, Md = tiny
    C = b.interfaces["end0"].columns
    em = eigenmodes(b.K, b.M, 5, free=True, coords=b.coords, frame="clamped", constraints=C)
    Cd = np.column_stack([c.getArray(readonly=True) for c in C])
    Z = scipy.linalg.null_space(Cd.T)
    lam, X = scipy.linalg.eigh(Z.T @ Kd @ Z, Z.T @ Md @ Z, subset_by_index=[0, 4])
    errs = frequency_errors(em.frequencies_hz, np.sqrt(lam) / (2 * math.pi))
    print("clamped-frame frequencies", em.frequencies_hz, "errors", errs)
    # As for the free modes: eigen round-off of both solvers (‖ZᵀKZ‖ <= ‖K‖ and λ_min(ZᵀMZ) >= λ_min(M) for
    # the orthonormal Z, whose own rounding is a backward error of a few ε, inside BACKWARD).
    w2max = omega_max_sq(b.K, b.M)
    d_slepc, d_dense = eig_bound(w2max, lam) * lam, _dense_eig_error(tiny_norms, lam)
    assert np.all(np.abs(errs) <= 0.5 * (d_slepc + d_dense) / lam), (errs, 0.5 * (d_slepc + d_dense) / lam)
    ref = ModeSet(_vecs_from_columns(b.K.createVecRight(), Z @ X), ("eigen",) * 5, np.zeros(5), tuple("abcde"))
    # 1 − MAC = sin² of the angle between the two vectors, each within (its eigenvalue error + its residual)
    # / gap of the exact mode (Davis–Kahan): SLEPc's Euclidean relative residual ρ (provenance) is
    # ‖r‖_{M⁻¹}/‖φ‖_M <= ρλ/λ_min(M). Plus the MAC's own rounding (four Gram entries).
    lam_min_m = tiny_norms[2]
    gap = np.array([min(abs(lam[i] - lam[j]) for j in range(len(lam)) if j != i) for i in range(len(lam))])
    rho = em.provenance["eigen"]["max_residual"]
    theta = (d_slepc + d_dense + rho * lam / lam_min_m) / gap
    mass = RHO * b.width * b.height * b.length
    pmax = np.array([node_max(v) for v in em.vectors])
    mac_round = 4 * integral_bound(b.M, mass, 1.0, 1.0, assembly=False) * pmax ** 2 / np.diag(em.project(b.M))
    one_minus = 1.0 - np.diag(mac(em, ref, b.M))
    assert np.all(np.abs(one_minus) <= theta ** 2 + mac_round), (one_minus, theta ** 2 + mac_round)
    # Cᵀφ = 0 is held by the constrained solves' Schur step, which leaves c_iᵀu at the rounding of its own
    # dot products and updates, γ_N |c_i|ᵀ(|y| + |Z||λ|) — no κ — and Krylov–Schur's combinations of such
    # vectors repeat it: SAFETY · γ_N ‖c_i‖ ‖φ‖ (a penalty instead of the exact step would leave ~1e-6).
    n = b.K.getSize()[0]
    for v in em.vectors:
        got = np.abs(b.interfaces["end0"].motion(v))
        bound = SAFETY * gamma(n + 7) * np.array([c.norm() for c in C]) * v.norm()
        assert np.all(got <= bound), (got / bound).max()


@pytest.mark.roundoff
def test_orthogonalise_gives_an_orthonormal_diagonal_set_and_drops_a_duplicate(body):
    em = eigenmodes(body.K, body.M, 8, free=True, coords=body.coords, rigid=True)
    loads = unit_loads(body.interfaces, LOAD_COMPONENTS)
    dup = [("end1.Fz again", loads[8][1].copy())]          # deliberately duplicated load vector
    fr = frequency_response_modes(body.K, body.M, loads + dup, free=True, first_hz=em.frequencies_hz[6])
    ms, dropped = orthogonalise(em.concat(fr), body.K, body.M)
    assert len(ms) == 6 + 8 + 12
    assert [d.generator for d in dropped] == [fr.generators[-1]]
    # The duplicate differs from its original only by the rounding of the two solves of (K − ω₀²M)u = p:
    # 2·solve_bound(κ), κ = ω_max²/ω₀² (the rigid modes lie ω₀² below the shift, the elastic ones 3ω₀²
    # above it) — ~1e-6, the size of orthogonalise's own DEPENDENCE_TOL; an independent load leaves O(1).
    w2max = omega_max_sq(body.K, body.M)
    w0sq = (2 * math.pi * fr.provenance["frm"]["omega0_hz"]) ** 2
    assert "linearly dependent" in dropped[0].reason and dropped[0].value < 2 * solve_bound(w2max / w0sq)
    # Independent measurement (ModeSet.project, not orthogonalise's own check).
    G, H = ms.project(body.M), ms.project(body.K)
    m_err = np.abs(G - np.eye(len(ms))).max()
    k_err = np.abs(H - np.diag(np.diag(H))).max() / np.abs(H).max()
    print(f"max |ΦᵀMΦ − I| = {m_err:.1e}, max offdiag ΦᵀKΦ / max = {k_err:.1e}")
    # Bounds: scales.orthonormal_set_bounds (the Gram–Schmidt chain, the products, the eigen residuals).
    mass = RHO * body.width * body.height * body.length
    Mb, Kb = orthonormal_set_bounds(body.K, body.M, ms, mass, em.provenance["eigen"]["max_residual"])
    w2 = (2 * math.pi * ms.frequencies_hz) ** 2
    off = ~np.eye(len(ms), dtype=bool)
    assert m_err <= Mb.max() and np.all(np.abs(G - np.eye(len(ms))) <= Mb), (np.abs(G - np.eye(len(ms))) / Mb).max()
    assert np.all(np.abs(H)[off] <= Kb[off]), (np.abs(H)[off] / Kb[off]).max()
    # Each vector's frequency is its Rayleigh quotient (the same products and eigh: Kb's diagonal);
    # eigenmodes keep theirs (eq. 32 ordering) to the eigenvalue round-off of SLEPc and of the block's
    # Ritz values (eig_bound(ω_max², ω²) each; half of it for a frequency).
    rq = Kb.diagonal()[6:] / w2[6:]
    assert np.all(np.abs(np.diag(H)[6:] / w2[6:] - 1) <= rq), (np.diag(H)[6:] / w2[6:] - 1, rq)
    assert ms.kinds == em.kinds + ("frm",) * 12
    f_tol = 0.5 * (rq[:8] + 2 * eig_bound(w2max, w2[6:14]))
    assert np.all(np.abs(ms.frequencies_hz[6:14] / em.frequencies_hz[6:] - 1) <= f_tol)
    # The re-diagonalised eigen block is the eigenmodes again: mixing angles (Kb_kl + ω²Mb_kl)/gap_kl,
    # 1 − MAC <= Σ angles² plus the MAC's own rounding (4 Gram entries: 4 Mb/SAFETY).
    sub = slice(6, 14)
    gaps = np.abs(np.subtract.outer(w2[sub], w2[sub])) + np.eye(8)
    theta2 = ((Kb[sub, sub] * (1 - np.eye(8)) / gaps) ** 2).sum(axis=1)
    one_minus = 1 - np.diag(mac(ms.subset(range(6, 14)), em.subset(range(6, 14)), body.M))
    assert np.all(np.abs(one_minus) <= theta2 + 4 * np.diag(Mb)[sub] / SAFETY), one_minus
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


@pytest.mark.roundoff
def test_modal_contribution_is_the_oscillator_amplitude():
    """Second method: |1/(ω̄² − ω_a² + 2iDω̄ω_a)| of the complex single-DOF response, times ω_a²."""
    fa, D = 50.0, 0.05
    f = np.array([10.0, 49.0, 50.0, 100.0, 300.0, 3000.0])
    w, wa = 2 * math.pi * f, 2 * math.pi * fa
    ref = wa**2 * np.abs(1.0 / (w**2 - wa**2 + 2j * D * w * wa))
    # Both evaluate w² − ω_a² identically (the one cancellation, near resonance); what differs is the last
    # few operations (a square root of a sum of squares vs a complex reciprocal and its modulus): <= 20
    # roundings between them, γ_20 relative.
    assert np.allclose(modal_contribution(f, fa, D), ref, rtol=gamma(20), atol=0)
    # ω̄ = 6 ω_a: c = 1/35 (η⁻² − 1 = 35) up to the damping term — the paper's ω_max = 6 ω_a. (36 − 1
    # loses nothing: a condition number 36/35; the 2π products and powers are the ~10 roundings.)
    assert modal_contribution([300.0], 50.0, 0.0)[0] == pytest.approx(1 / 35, rel=gamma(10), abs=0)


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
    m_eff,n/m = 4/(β_nL)² · σ-terms; Blevins). Bar 1 m, 40 x 50 mm (L/h = 20..25).

    Tolerance 1.5 % (theory, not round-off): shear deformation and rotary inertia (Timoshenko) change
    mode n by terms of relative order (β_n r)², r = h/√12 the radius of gyration: 0.07 %, 0.46 %,
    1.3 % for modes 1–3 about the 50 mm side (less about the 40 mm one); the interface clamp (a held
    rigid fit, the patch itself deformable) softens the root a little more. The Q2 discretisation
    error (h = 20 mm, O(h⁴) in the eigenvalues) is far smaller. A mode set that missed a bending mode
    or a wrong reference point would be off by tens of %.
    """
    b = bar(size=0.02, length=1.0, width=0.04, height=0.05)
    C, p = b.interfaces["end0"].columns, b.interfaces["end0"].point
    em = eigenmodes(b.K, b.M, 6, free=False, constraints=C)
    frac = effective_mass(em, b.M, b.coords, p)[:, :3] / (RHO * 0.04 * 0.05 * 1.0)
    bend = np.sort(frac[:, :2].max(axis=1))[::-1]           # each mode bends in x or y
    print("effective mass fractions", np.round(frac, 4))
    assert np.allclose(bend[0::2], [0.6131, 0.1883, 0.0647], rtol=0.015), bend
    assert np.allclose(bend[1::2], [0.6131, 0.1883, 0.0647], rtol=0.015), bend


@pytest.mark.roundoff
def test_effective_masses_of_all_modes_sum_to_the_mass_less_the_support_share():
    """All N − 6 modes (dense): Σ_k m_eff,kd = r_dᵀMr_d − [(CᵀM⁻¹C)⁻¹]_dd exactly (module doc of quality)."""
    b = bar(size=0.03, length=0.15)                  # 825 DOFs: all modes, densely
    Kd, Md = _dense(b.K), _dense(b.M)
    C, p = b.interfaces["end0"].columns, b.interfaces["end0"].point
    Cd = np.column_stack([c.getArray(readonly=True) for c in C])
    Z = scipy.linalg.null_space(Cd.T)
    _, X = scipy.linalg.eigh(Z.T @ Kd @ Z, Z.T @ Md @ Z)
    Phi = Z @ X
    ms = ModeSet(_vecs_from_columns(b.K.createVecRight(), Phi), ("eigen",) * Phi.shape[1],
                 np.zeros(Phi.shape[1]), tuple(map(str, range(Phi.shape[1]))), "mass")
    total = np.diag(rigid_mass_matrix(b.M, b.coords, p))
    mass = RHO * b.width * b.height * b.length
    assert total[:3] == pytest.approx(mass, rel=integral_bound(b.M, mass, 1, 1) / mass, abs=0)   # tᵀMt
    S = Cd.T @ np.linalg.solve(Md, Cd)
    share = np.diag(np.linalg.inv(S))
    sums = effective_mass(ms, b.M, b.coords, p).sum(axis=0)
    # Round-off: the identity needs Φ M-orthonormal and complete; the dense eigh makes XᵀBX = I to
    # ε κ(B) (Cholesky reduction; B = ZᵀMZ, κ(B) <= κ(M)), so the sum of all N − 6 modes carries
    # solve_bound(κ(M)) of r_dᵀMr_d; the support share goes through a solve with M and one with the
    # 6×6 CᵀM⁻¹C: solve_bound(κ(M)·κ(CᵀM⁻¹C)) of itself. SAFETY for the chained factorisations.
    # ~1e-10 of the mass, where a missing mode or a wrong share is 1e-3 and more of it.
    kappa_m = cond(Md)
    atol = solve_bound(kappa_m, total, safety=SAFETY) + solve_bound(kappa_m * cond(S), share, safety=SAFETY)
    assert np.all(np.abs(sums - (total - share)) <= atol), (np.abs(sums - (total - share)) / atol).max()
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
import json, math, numpy as np
from mpi4py import MPI
from tests.reduction.bodies import bar
from tests.reduction.scales import integral_bound, mass_min, omega_max_sq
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
# Scales for the bounds (the same on every rank): ω_max², λ_min(M), the rigid modes' rounding angle, the
# next eigenvalue above each computed set (the gap of its highest mode).
f_next = eigenmodes(b.K, b.M, 7, free=True, coords=b.coords).frequencies_hz[-1]
fc_next = eigenmodes(b.K, b.M, 5, free=True, coords=b.coords, frame="clamped",
                     constraints=b.interfaces["end0"].columns).frequencies_hz[-1]
mass = 7850.0 * b.width * b.height * b.length
mu = np.array(em.provenance["rigid"]["principal_moments"])
half = 0.5 * math.sqrt(b.width ** 2 + b.height ** 2 + b.length ** 2)
gap_j = min(abs(mu[i] - mu[j]) for i in range(3) for j in range(3) if i != j)
rigid_theta = (3 * integral_bound(b.M, mass, half, half) / gap_j
               + 2 * integral_bound(b.M, mass, 1.0, 2 * half) / mass / math.sqrt(mu.min() / mass))
out = {"f": ms.frequencies_hz.tolist(), "f_clamped": cl.frequencies_hz.tolist(), "f_ir": ms_ir.frequencies_hz.tolist(),
       "kinds": list(ms.kinds), "kinds_ir": list(ms_ir.kinds), "omega0_hz": fr.provenance["frm"]["omega0_hz"],
       "f_next": f_next, "fc_next": fc_next, "w2max": omega_max_sq(b.K, b.M), "m_min": mass_min(b.M), "rigid_theta": rigid_theta,
       "c_norm": [c.norm() for c in b.interfaces["end1"].columns],
       "B": [b.interfaces["end1"].motion(v).tolist() for v in ms.vectors],
       "B_clamped": [b.interfaces["end1"].motion(v).tolist() for v in cl.vectors]}
if MPI.COMM_WORLD.rank == 0:
    print("JSON" + json.dumps(out))
"""


def _run(ranks):
    out = run_python(MPI_SNIPPET, ranks=ranks).stdout
    return json.loads(next(line for line in out.splitlines() if line.startswith("JSON"))[4:])


def _same_up_to_sign(a, b, tol):
    """Rows of a and b equal up to sign, |a_i − s b_i| <= tol_i componentwise (tol: rows of bounds)."""
    a, b = np.asarray(a), np.asarray(b)
    for x, y, t in zip(a, b, np.broadcast_to(tol, a.shape)):
        s = 1.0 if x @ y >= 0 else -1.0
        assert np.all(np.abs(x - s * y) <= t), (x, y, t)


def _gaps(w2):
    w2 = np.asarray(w2)
    return np.array([min(abs(w2[i] - w2[j]) for j in range(len(w2)) if j != i) for i in range(len(w2))])


@pytest.mark.mpi
@pytest.mark.roundoff
def test_two_ranks_give_the_serial_mode_sets():
    """The same discrete problems on 1 and 2 ranks: equal to round-off of each run (another partition
    sums in another order), twice the bound of one run against the exact values.

    * eigenmodes: eigenvalue eig_bound(ω_max², ω²) (half of it for a frequency), vector angle
      BACKWARD·ω_max²/gap in the M-norm (SLEPc's tolerance 1e-10 enters squared);
    * frequency-response modes (solves of K − ω₀²M, κ = ω_max²/ω₀²): the subspace moves by
      solve_bound(κ) in the energy norm, a Ritz value ω̄² by 2·solve_bound(κ)·ω₀/ω̄ relative and a
      re-diagonalised vector by solve_bound(κ)·(1 + 2ω₀ω̄/gap); inertia-relief modes likewise with the
      lowest elastic ω₁ for ω₀ (their 3-2-1 support's soft, nearly rigid directions are projected out; SAFETY);
    * rigid modes: the rounding of their construction (rigid_theta: axes E/gap of the inertia tensor,
      the centre's shift relative to the radius of gyration);
    * an interface value c·φ moves by ‖c‖·(angle)/√λ_min(M) (M-norm to Euclidean).
    ~1e-7 here; an assembly or partition error changes frequencies by 1e-4 and more.
    """
    one, two = _run(1), _run(2)
    w2max, w0 = one["w2max"], 2 * math.pi * one["omega0_hz"]
    for key, kinds_key in (("f", "kinds"), ("f_clamped", None), ("f_ir", "kinds_ir")):
        f1, f2 = np.array(one[key]), np.array(two[key])
        kinds = one[kinds_key] if kinds_key else ["eigen"] * len(f1)
        el = f1 > 0                                   # rigid modes: 0 on both
        assert np.all(f2[~el] == 0)
        rel = np.abs(f2[el] / f1[el] - 1)
        w = 2 * math.pi * f1
        w1 = w[[k == "eigen" for k in kinds]].min()
        bound = np.array([eig_bound(w2max, wi ** 2) if k == "eigen" else
                          2 * 2 * BACKWARD * w2max / (wi * (w0 if k == "frm" else w1)) * (1 if k == "frm" else SAFETY)
                          for wi, k in zip(w[el], np.asarray(kinds)[el])])
        print(key, "max relative difference", rel.max(), "max of it / bound", (rel / bound).max())
        assert np.all(rel <= bound), (key, rel, bound)
    # Interface values Bᵀφ: same up to sign.
    for key, f, kinds, f_next in (("B", one["f"], one["kinds"], one["f_next"]),
                                  ("B_clamped", one["f_clamped"], ["eigen"] * 4, one["fc_next"])):
        w2 = (2 * math.pi * np.array(f)) ** 2
        gaps = np.full(len(f), np.inf)
        for kind in ("eigen", "frm"):
            sel = np.array([k == kind for k in kinds])
            extra = [(2 * math.pi * f_next) ** 2] if kind == "eigen" else []   # the eigenvalue above the set
            gaps[sel] = _gaps(np.r_[w2[sel], extra])[:sel.sum()]
        theta = np.array([one["rigid_theta"] if k == "rigid" else
                          BACKWARD * w2max / gaps[i] if k == "eigen" else
                          solve_bound(w2max / w0 ** 2) * (1 + 2 * w0 * math.sqrt(w2[i]) / gaps[i])
                          for i, k in enumerate(kinds)])
        tol = 2 * np.outer(theta, one["c_norm"]) / math.sqrt(one["m_min"])
        _same_up_to_sign(one[key], two[key], tol)
