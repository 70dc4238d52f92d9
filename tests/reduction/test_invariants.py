"""Floating-frame invariants against closed forms and a second method.

The body is the steel box [0, a] x [0, b] x [0, c] (bar builder), off the
origin so that the parallel-axis terms are exercised. Closed forms (ρ = 7850):
m = ρabc, S = m (a, b, c)/2, I_xx = m (b² + c²)/3, I_xy = −m ab/4, ... about
the origin. The consistent mass matrix and the UFL forms integrate these
polynomials exactly on straight-sided cells, so what is left is rounding: every
bound below is γ_n of the terms' magnitudes (:func:`_integral_bound`), ~1e-12 of
the quantity's scale m, m·R or m·R² — while a lumped mass, a quadrature too low
or a lost parallel-axis term is wrong by 1e-4 to 1.

Rigid fields (translations e_i, rotations e_i × x about the origin) lie in
the displacement space, so every node-wise term of them has a closed form in
m, S and I (derived in each test); elastic free-free eigenmodes are checked
for the Buckens conditions and against a dense re-computation with the
kron/skew matrices Exudyn uses (an independent implementation).
"""
from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from meshes.options import MeshOptions
from meshes.primitives import build_bar
from reduction.damping import reduced_damping
from reduction.eigenmodes import eigenmodes, rigid_body_modes
from reduction.invariants import floating_frame_invariants, frame_coupling, nodewise_cross
from reduction.modeset import ModeSet
from reduction.rigid_modes import rigid_mode_vecs
from reference.body_mesh import from_gmsh_model
from reference.components import skew
from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
from reference.patch_nodes import patch_nodes
from reference.stress_modes import CellStress
from tests.reduction.scales import LEBESGUE, cells_per_node, gram_bound, integral_bound, omega_max_sq
from tests.reduction.scales import node_max as _node_max
from tests.tolerances import EPS, SAFETY, cond, eig_bound, gamma, solve_bound

pytestmark = pytest.mark.roundoff

A, B, C, RHO = 0.08, 0.05, 0.4, 7850.0
MASS = RHO * A * B * C
S_REF = MASS * np.array([A, B, C]) / 2
I_REF = MASS * np.array([[(B * B + C * C) / 3, -A * B / 4, -A * C / 4],
                         [-A * B / 4, (A * A + C * C) / 3, -B * C / 4],
                         [-A * C / 4, -B * C / 4, (A * A + B * B) / 3]])
R = float(np.sqrt(A * A + B * B + C * C))     # |x| <= R on the box (its far corner)

# Round-off model (tests/reduction/scales.py, integral_bound): every quantity here is an integral
# ∫ρ u·v dV of two fields, by quadrature or as uᵀMv, and carries at most γ_n·Λ²·m·max|u|·max|v|
# (n = N + k + c·125 + 10 terms, c cells at a node, Λ <= 2), about 5e-12 of m·max|u|·max|v| on this box.


def _integral_bound(M, u_max, v_max, assembly: bool = True, cells: int = 8) -> float:
    return integral_bound(M, MASS, u_max, v_max, assembly, cells)


def _within(a, b, bound):
    """(all |a − b| <= bound, largest ratio |a − b| / bound) — for the assertion and its message."""
    d = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    bound = np.broadcast_to(np.asarray(bound, dtype=float), d.shape)
    return bool(np.all(d <= bound)), float((d / bound).max(initial=0.0))


def _body(hexes: bool, size: float):
    return from_gmsh_model(MPI.COMM_WORLD, lambda g: build_bar(MeshOptions(size=size, hex=hexes, order=1),
                                                               length=C, width=A, height=B), source="box")


@pytest.fixture(scope="module")
def hex_box():
    body = _body(True, 0.025)
    eb = elastic_body(body, degree=2, materials="E=210e9,nu=0.3,rho=7850")
    return eb, assemble_stiffness(eb), assemble_mass(eb)


@pytest.fixture(scope="module")
def elastic(hex_box):
    eb, K, M = hex_box
    modes = eigenmodes(K, M, 6, free=True, coords=eb.owned_node_coordinates())
    return modes, floating_frame_invariants(eb, modes, M, K)


@pytest.fixture(scope="module")
def modal_bounds(hex_box, elastic):
    """Elementwise bounds of |ΦᵀMΦ − I| and |ΦᵀKΦ − diag(ω²)| of the free-free eigenmodes.

    ΦᵀMΦ: SLEPc's M-orthogonalisation of its Krylov basis, the projection of R, the normalisation
    φᵀMφ = 1 and this measurement are each a rounding of one ∫ρ φ_i·φ_j: SAFETY of _integral_bound
    for the chain. ΦᵀKΦ: the computed products (scales.form_bound: γ_k‖K‖_∞‖φ_i‖‖φ_j‖ + γ_N|φ_i|ᵀ|Kφ_j|),
    plus ω²·(the M bound) — φ_iᵀKφ_j = ω_j²φ_iᵀMφ_j + φ_iᵀr_j, and for shift-and-invert Ritz vectors
    φ_iᵀr_j is of second order in the residuals — plus, on the diagonal, the eigenvalue's own round-off
    eig_bound(ω_max², ω²)·ω² (ω_max²: the body's largest eigenvalue, scales.omega_max_sq).
    """
    eb, K, M = hex_box
    modes, inv = elastic
    w2 = (2 * np.pi * modes.frequencies_hz) ** 2
    pmax = np.array([_node_max(v) for v in modes.vectors])
    Mb = SAFETY * _integral_bound(M, 1.0, 1.0, assembly=False) * np.outer(pmax, pmax)
    Kb = (gram_bound(K, modes.vectors, modes.vectors) + np.maximum.outer(w2, w2) * Mb
          + np.diag(eig_bound(omega_max_sq(K, M), w2) * w2))
    return Mb, Kb


@pytest.mark.parametrize("hexes", [True, False], ids=["Q2-hex", "P2-tet"])
def test_box_mass_centre_and_inertia_match_closed_forms(hexes, hex_box):
    eb = hex_box[0] if hexes else elastic_body(_body(False, 0.04), degree=2, materials="E=210e9,nu=0.3,rho=7850")
    M = hex_box[2] if hexes else assemble_mass(eb)
    empty = ModeSet((), (), np.zeros(0), ())
    inv = floating_frame_invariants(eb, empty, M, M)
    # Bounds (module comment): m = ∫ρ·1·1, S = ∫ρ·1·x (|x| <= R), I = ∫ρ(x·x δ − x xᵀ), two products of
    # size R² in a term; c = S/m: |ΔS|/m + |c||Δm|/m. ~5e-12 of m, m·R, m·R² (the closed forms
    # themselves carry a few ε). c: the cells at a node (8 on the hexahedral grid, more on tetrahedra).
    c = cells_per_node(eb)
    b_m, b_s, b_i = (_integral_bound(M, 1, 1, cells=c), _integral_bound(M, 1, R, cells=c),
                     2 * _integral_bound(M, R, R, cells=c))
    assert abs(inv.mass - MASS) <= b_m, (inv.mass - MASS, b_m)
    for got, ref, bound in ((inv.first_moment, S_REF, b_s), (inv.centre_of_mass, [A / 2, B / 2, C / 2], 2 * b_s / MASS),
                            (inv.inertia, I_REF, b_i),
                            # The same from the consistent M and the nodal positions (Exudyn's Mtt, chiU, inertiaLocal).
                            (inv.nodal_mass_matrix, MASS * np.eye(3), b_m), (inv.nodal_first_moment, S_REF, b_s),
                            (inv.nodal_inertia, I_REF, b_i)):
        ok, ratio = _within(got, ref, bound)
        assert ok, (np.asarray(got) - ref, ratio)


def _rigid_fields(eb, M):
    """Translations e_x, e_y, e_z and rotations e_i × x about the origin (not normalised)."""
    vecs = rigid_mode_vecs(M.createVecRight(), eb.owned_node_coordinates(), centre=(0.0, 0.0, 0.0))
    names = ("tx", "ty", "tz", "rx", "ry", "rz")
    return ModeSet(vecs, ("static",) * 6, np.full(6, np.nan), names)


def test_node_wise_terms_of_rigid_fields_match_closed_forms(hex_box):
    """Every Exudyn-layout term for φ = e_i and φ = e_i × x, from m, S and I alone.

    With skew(a)ᵀ skew(b) = (a·b) I − b aᵀ and I = tr(X) I − X for X = ∫ρ x xᵀ dV:
      C_t:  e_i -> m e_i;            e_i × x -> e_i × S
      C_r:  e_i -> −S × e_i;         e_i × x -> −I e_i
      I1:   e_i -> 2(S·e_i) I − S e_iᵀ − e_i Sᵀ;   e_i × x -> Ω I − I Ω  (Ω = skew(e_i))
      Ψ̃ᵀMΨ (block j,k = −∫ρ φ_j × φ_k):       translations: −m e_j × e_k
      Ψ̃ᵀMΨ̃ (block i,j = ∫ρ (φ_i·φ_j) I − φ_j φ_iᵀ):  translations: m (δ_ij I − e_j e_iᵀ)
      Φ_tᵀMΨ̃ (block j = ∫ρ skew(φ_j)):  e_i -> m skew(e_i);   e_i × x -> skew(e_i × S)
      x̃ᵀMΨ̃ (block j = ∫ρ (x·φ_j) I − φ_j xᵀ):  e_i -> (S·e_i) I − e_i Sᵀ

    Each term is one Gram entry ∫ρ u·v of two of: Φ_t (|u| = 1), x̃ (|u| <= R), a translation (1) or a
    rotation e_i × x (<= R), or their node-wise skews (the same sizes): bound _integral_bound(|u|, |v|);
    an I1 block is x̃ᵀMψ̃_j plus its transpose (twice).
    """
    eb, K, M = hex_box
    inv = floating_frame_invariants(eb, _rigid_fields(eb, M), M, K)
    E = np.eye(3)
    m, S, I = MASS, S_REF, I_REF
    b_tt, b_tr, b_rr = _integral_bound(M, 1, 1), _integral_bound(M, 1, R), _integral_bound(M, R, R)
    checks = []
    for i in range(3):
        e, Om = E[i], skew(E[i])
        checks += [
            (inv.translational_coupling[:, i], m * e, b_tt),
            (inv.translational_coupling[:, 3 + i], np.cross(e, S), b_tr),
            (inv.rotational_coupling[:, i], -np.cross(S, e), b_tr),
            (inv.rotational_coupling[:, 3 + i], -I @ e, b_rr),
            (inv.inertia_first_order[i], 2 * (S @ e) * E - np.outer(S, e) - np.outer(e, S), 2 * b_tr),
            (inv.inertia_first_order[3 + i], Om @ I - I @ Om, 2 * b_rr),
            (inv.phit_m_psi_tilde[:, 3 * i: 3 * i + 3], m * Om, b_tt),
            (inv.phit_m_psi_tilde[:, 9 + 3 * i: 12 + 3 * i], skew(np.cross(e, S)), b_tr),
            (inv.xref_tilde_m_psi_tilde[:, 3 * i: 3 * i + 3], (S @ e) * E - np.outer(e, S), b_tr),
        ]
        for k in range(3):
            checks.append((inv.psi_tilde_m_psi[3 * i: 3 * i + 3, k], -m * np.cross(e, E[k]), b_tt))
            checks.append((inv.psi_tilde_m_psi_tilde[3 * i: 3 * i + 3, 3 * k: 3 * k + 3],
                           m * ((i == k) * E - np.outer(E[k], e)), b_tt))
    for n, (got, ref, bound) in enumerate(checks):
        ok, ratio = _within(got, ref, bound)
        assert ok, (n, np.asarray(got) - ref, ratio)


def test_buckens_frame_elastic_modes_have_no_coupling(hex_box, elastic):
    """Free-free eigenmodes, rigid modes deflated: ∫ρ φ dV = 0 and ∫ρ x × φ dV = 0.

    Normalisation: |C_t,ij| / (√m ‖φ_j‖_M) and |C_r,ij| / (√(x̃ᵀMx̃)_ii ‖φ_j‖_M), each a cosine in the
    M inner product (Cauchy–Schwarz bound 1), whatever the scaling.

    Bound: eigenmodes() removes the rigid part of each solver vector once, φ = v − R (RᵀMv) (R: the
    six M-orthonormal rigid modes about the centre of mass), so for a rigid field g = Σ_k a_k r_k
    (a = RᵀMg) the exact gᵀMφ of the computed φ is what rounding left of it: the coefficients
    RᵀMv (each within _integral_bound(|r_k|, |φ|)), the update's own rounding (7 terms a DOF, less) and
    the measurement of gᵀMφ (_integral_bound(|g|, |φ|)):
        |gᵀMφ| <= (2 Σ_k |a_k| max|r_k| + max|g|) · γ_n Λ² m max|φ|
    ((RᵀMR − I)·RᵀMv, a product of two small quantities (~1e-15 · 1e-7), is negligible). As a cosine
    ~3e-11; a mode not made mean-axis keeps the solver's RᵀMv ~ 1e-7, a wrong frame O(1).
    """
    eb, K, M = hex_box
    modes, inv = elastic
    ct, cr = frame_coupling(inv)
    rig = rigid_body_modes(M, eb.owned_node_coordinates())
    rmax = np.array([_node_max(r) for r in rig.vectors])
    pmax = np.array([_node_max(v) for v in modes.vectors])
    X = eb.owned_node_coordinates().reshape(-1)
    fields = {"t": rigid_mode_vecs(M.createVecRight(), eb.owned_node_coordinates())[:3], "r": []}
    for k in range(3):                                     # columns of x̃: x × e_k
        v = M.createVecRight()
        v.setArray(nodewise_cross(X, k))
        fields["r"].append(v)
    mv = M.createVecLeft()
    norms = np.sqrt(np.abs(np.diag(inv.modal_mass)))
    for key, coupling, gram_diag in (("t", inv.translational_coupling, np.diag(inv.nodal_mass_matrix)),
                                     ("r", inv.rotational_coupling, np.diag(inv.nodal_inertia))):
        gsize = np.array([_node_max(g) for g in fields[key]])
        a = []
        for g in fields[key]:
            M.mult(g, mv)
            a.append(np.abs(rig.dot(mv)))
        lead = 2 * np.array(a) @ rmax + gsize                              # (3,)
        bound = np.outer(lead, pmax) * _integral_bound(M, 1.0, 1.0, assembly=False)
        cosine = np.abs(coupling) / (np.sqrt(gram_diag)[:, None] * norms[None, :])
        bound_cos = bound / (np.sqrt(gram_diag)[:, None] * norms[None, :])
        assert np.all(cosine <= bound_cos), (key, (cosine / bound_cos).max(), bound_cos.max())
        assert (ct if key == "t" else cr) == pytest.approx(cosine.max(), rel=10 * EPS)  # frame_coupling's measure
    # ... while the elastic modes do carry inertia terms (so the test is not vacuous).
    assert np.abs(inv.inertia_first_order).max() > 1e-3 * np.sqrt(MASS) * C


def test_modal_mass_and_stiffness(hex_box, elastic, modal_bounds):
    eb, K, M = hex_box
    modes, inv = elastic
    Mb, Kb = modal_bounds
    omega2 = (2 * np.pi * modes.frequencies_hz) ** 2
    ok, ratio = _within(inv.modal_mass, np.eye(6), Mb)
    assert ok, ratio
    ok, ratio = _within(inv.modal_stiffness, np.diag(omega2), Kb)   # ~1e-9 of ω²: |K||φ| cancels 1e5-fold
    assert ok, ratio
    # The UFL functionals (reference/inertia_forms.py) give the same couplings and first-order terms:
    # inv.consistency holds |nodal − UFL| / scale with the scales of reduction/invariants._consistency
    # (m, m·ℓ, m·ℓ², √m·φ, √m·ℓ·φ, 2√m·ℓ·φ; ℓ = √(tr I/m), φ = max ‖φ_j‖_M); each side is one integral
    # within _integral_bound of its fields (x: R, an I1 term two products), the difference within twice that.
    ell = np.sqrt(np.trace(inv.inertia) / inv.mass)
    phi, pmax = np.sqrt(np.abs(np.diag(inv.modal_mass))).max(), max(_node_max(v) for v in modes.vectors)
    sm = np.sqrt(inv.mass)
    bounds = {"mass": _integral_bound(M, 1, 1) / MASS, "first_moment": _integral_bound(M, 1, R) / (MASS * ell),
              "inertia": 2 * _integral_bound(M, R, R) / (MASS * ell ** 2),
              "translational_coupling": _integral_bound(M, 1, pmax) / (sm * phi),
              "rotational_coupling": _integral_bound(M, R, pmax) / (sm * ell * phi),
              "inertia_first_order": 2 * _integral_bound(M, R, pmax) / (2 * sm * ell * phi)}
    assert set(inv.consistency) == set(bounds)
    for key, value in inv.consistency.items():
        assert value <= 2 * bounds[key], (key, value, 2 * bounds[key])


def _dense(A, n):
    ai, aj, av = A.getValuesCSR()
    import scipy.sparse as sp
    return sp.csr_matrix((av, aj, ai), shape=(n, n)).toarray()


def _skew_stack(v):
    """Exudyn's ComputeSkewMatrix: (3n,) -> (3n, 3); (3n, m) -> (3n, 3m)."""
    v = np.atleast_2d(v.T).T
    n = v.shape[0] // 3
    out = np.zeros((3 * n, 3 * v.shape[1]))
    for j in range(v.shape[1]):
        for i in range(n):
            out[3 * i: 3 * i + 3, 3 * j: 3 * j + 3] = skew(v[3 * i: 3 * i + 3, j])
    return out


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="dense re-computation gathers nothing: serial only")
def test_gyroscopic_terms_match_dense_recomputation(hex_box, elastic):
    """Ψ̃ᵀMΨ, Ψ̃ᵀMΨ̃, Φ_tᵀMΨ̃, x̃ᵀMΨ̃ of elastic modes vs dense matrices built as Exudyn builds them.

    Both sides are Gram products with the same assembled M in another summation order (dense BLAS adds
    the zeros exactly): each within _integral_bound(|u|, |v|, assembly=False) of the exact product of its
    columns' sizes (ψ_j × e_k: |φ_j|; x × e_k: R; Φ_t: 1), the difference within twice that, ~1e-11 of
    the entries — a skew of the wrong sign or a transposed block is wrong by the entry itself.
    """
    eb, K, M = hex_box
    modes, inv = elastic
    n = M.getSize()[0]
    Md = _dense(M, n)
    Psi = modes.local_array()
    X = eb.owned_node_coordinates().reshape(-1)
    Pt, Xt, Phit = _skew_stack(Psi), _skew_stack(X), np.kron(np.ones((n // 3, 1)), np.eye(3))
    pmax = np.array([_node_max(Psi[:, j]) for j in range(Psi.shape[1])])
    ptmax = np.repeat(pmax, 3)
    unit = 2 * _integral_bound(M, 1.0, 1.0, assembly=False)
    for name, got, ref, rows, cols in (
            ("psi_tilde_m_psi", inv.psi_tilde_m_psi, Pt.T @ Md @ Psi, ptmax, pmax),
            ("psi_tilde_m_psi_tilde", inv.psi_tilde_m_psi_tilde, Pt.T @ Md @ Pt, ptmax, ptmax),
            ("phit_m_psi_tilde", inv.phit_m_psi_tilde, Phit.T @ Md @ Pt, np.ones(3), ptmax),
            ("xref_tilde_m_psi_tilde", inv.xref_tilde_m_psi_tilde, Xt.T @ Md @ Pt, np.full(3, R), ptmax),
            ("nodal_inertia", inv.nodal_inertia, Xt.T @ Md @ Xt, np.full(3, R), np.full(3, R))):
        ok, ratio = _within(got, ref, unit * np.outer(rows, cols))
        assert ok, (name, ratio)


def test_damping_models(elastic, modal_bounds):
    modes, inv = elastic
    Mb, Kb = modal_bounds
    Mr, Kr = inv.modal_mass, inv.modal_stiffness
    w = 2 * np.pi * modes.frequencies_hz
    # Rayleigh: each mode's ratio ζ_i = α/(2ω_i) + βω_i/2 (diagonal basis: D_ii / (2ω_i)). D_ii = αMr_ii + βKr_ii
    # differs from α + βω_i² by α·Mb_ii + β·Kb_ii (modal_bounds), plus a few ε of the products.
    alpha, beta = 0.5, 1e-6
    D = reduced_damping(Mr, Kr, "rayleigh", alpha=alpha, beta=beta)
    rtol = (alpha * np.diag(Mb) + beta * np.diag(Kb)) / (alpha + beta * w ** 2) + 4 * EPS
    ok, ratio = _within(np.diag(D) / (2 * w), alpha / (2 * w) + beta * w / 2, rtol * (alpha / (2 * w) + beta * w / 2))
    assert ok, ratio
    # Modal: ζ for every mode, also in a non-orthogonal basis T (D transforms as Tᵀ D T).
    # D = (Mr V) diag(2ζ√λ) (Mr V)ᵀ from eigh(Kr, Mr): √λ_i differs from ω_i by half of Kb_ii/ω_i² + Mb_ii
    # (Mr, Kr as above) and of the dense eigenvalue's round-off eig_bound(‖Kr‖, λ_i).
    T = np.eye(6) + 0.1 * np.random.default_rng(1).standard_normal((6, 6))
    Dm = reduced_damping(Mr, Kr, "modal", ratio=0.02)
    rtol = np.diag(Kb) / w ** 2 + np.diag(Mb) + eig_bound(np.abs(Kr).max(), w ** 2)
    ok, ratio = _within(np.diag(Dm) / (2 * w), 0.02, rtol * 0.02)
    assert ok, ratio
    # The transformed pencil (TᵀKrT, TᵀMrT) is the same model in other coordinates: its eigen decomposition
    # is conditioned by κ(TᵀMrT) (the basis) times the spread ω_max²/ω_min² of its eigenvalues; D_T and
    # Tᵀ D T are then equal to solve_bound(κ, max|D_T|), SAFETY for the chained Cholesky, eigh and
    # products — ~1e-10 of D, where a D that did not transform as Tᵀ D T would be off by O(10 %).
    MT, KT = T.T @ Mr @ T, T.T @ Kr @ T
    DT = reduced_damping(MT, KT, "modal", ratio=0.02)
    kappa = cond(MT) * w.max() ** 2 / w.min() ** 2
    assert np.allclose(DT, T.T @ Dm @ T, rtol=0, atol=solve_bound(kappa, np.abs(DT).max(), safety=SAFETY))


def test_patch_weights_give_the_patch_mean(hex_box):
    """Σ w_k = 1 and Σ w_k x_k = the patch centroid (end1: z = C, centroid (A/2, B/2, C)).

    Round-off: w_k = ∫N_k dA / A; Σ_k w_k and Σ_k w_k x_k are, like A itself, sums of <= n_patch +
    4·25 + 10 terms (the patch nodes; an entry sums <= 4 facets × <= 25 quadrature points) whose
    magnitudes add up to <= Λ·A·(1 or R) (Σ_k |N_k| <= Λ); each side carries γ_n of that.
    """
    eb, _, _ = hex_box
    nodes, w = patch_nodes(eb, "end1")
    comm = eb.mesh.comm
    first = eb.V.dofmap.index_map.local_range[0]
    X = eb.owned_node_coordinates()[nodes - first]
    n_terms = 2 * comm.allreduce(len(nodes)) + 4 * 25 + 10
    # The nodes lie on z = C up to the rounding of their coordinates (a convex combination of the cell's
    # corners, a few ε of C) — not to the default atol 1e-8 m, 1e-7 of the bar.
    assert np.allclose(X[:, 2], C, rtol=0, atol=gamma(16) * C)
    assert comm.allreduce(w.sum()) == pytest.approx(1.0, rel=2 * gamma(n_terms) * LEBESGUE, abs=0)
    assert np.allclose(comm.allreduce(w @ X), [A / 2, B / 2, C], rtol=0, atol=2 * gamma(n_terms) * LEBESGUE * R)


def test_cell_stress_of_a_uniform_strain(hex_box):
    """u = E x with a constant symmetric strain E: σ = λ tr(E) I + 2μ E in every cell (Hooke, closed form).

    Round-off: ∇u_h = Σ_a u_a ⊗ ∇φ_a over a cell's 27 nodes cancels |u_a| <= ‖E‖R down to |E|: with
    Σ_a |∂_jφ_a| <= 12.5/h (1D quadratic: Σ|φ'| <= 8/h, Σ|φ| <= 1.25; h the shortest cell edge) each
    strain carries <= γ_{40}·‖E‖R·12.5√3/h (u_a = E x_a's own rounding included), σ multiplies it by at
    most 3λ + 2μ, the cell mean (positive weights) keeps it: ~1e-11 of σ, where a wrong Lamé constant
    or Voigt order is wrong by O(1).
    """
    eb, K, _ = hex_box
    E = np.array([[1.0, 0.2, -0.1], [0.2, -0.5, 0.3], [-0.1, 0.3, 0.25]]) * 1e-4
    v = K.createVecRight()
    v.setArray((eb.owned_node_coordinates() @ E.T).reshape(-1))
    sig = CellStress(eb)(v)
    nu, Y = 0.3, 210e9
    lam, mu = Y * nu / ((1 + nu) * (1 - 2 * nu)), Y / (2 * (1 + nu))
    ref = lam * np.trace(E) * np.eye(3) + 2 * mu * E
    voigt = np.array([ref[0, 0], ref[1, 1], ref[2, 2], ref[1, 2], ref[0, 2], ref[0, 1]])
    xs = eb.owned_node_coordinates()
    # Q2 nodes of the structured box sit at half-cell spacing: h = 2 × the smallest coordinate step.
    h = 2 * min(np.diff(np.unique(np.round(xs[:, d], 9))).min() for d in range(3))
    h = MPI.COMM_WORLD.allreduce(h, op=MPI.MIN)
    bound = (3 * lam + 2 * mu) * gamma(40) * np.linalg.norm(E, 2) * R * 12.5 * np.sqrt(3) / h
    assert np.abs(sig - voigt).max() <= bound, (np.abs(sig - voigt).max(), bound)
