"""Floating-frame invariants against closed forms and a second method.

The body is the steel box [0, a] x [0, b] x [0, c] (bar builder), off the
origin so that the parallel-axis terms are exercised. Closed forms (ρ = 7850):
m = ρabc, S = m (a, b, c)/2, I_xx = m (b² + c²)/3, I_xy = −m ab/4, ... about
the origin. The consistent mass matrix and the UFL forms integrate these
polynomials exactly on straight-sided cells, so the tolerance is rounding:
1e-10 relative (measured ~1e-15).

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
from reduction.eigenmodes import eigenmodes
from reduction.invariants import floating_frame_invariants, frame_coupling
from reduction.modeset import ModeSet
from reduction.rigid_modes import rigid_mode_vecs
from reference.body_mesh import from_gmsh_model
from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
from reference.interfaces import skew
from reference.patch_nodes import patch_nodes
from reference.stress_modes import CellStress

A, B, C, RHO = 0.08, 0.05, 0.4, 7850.0
MASS = RHO * A * B * C
S_REF = MASS * np.array([A, B, C]) / 2
I_REF = MASS * np.array([[(B * B + C * C) / 3, -A * B / 4, -A * C / 4],
                         [-A * B / 4, (A * A + C * C) / 3, -B * C / 4],
                         [-A * C / 4, -B * C / 4, (A * A + B * B) / 3]])
RTOL = 1e-10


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


def _rel(a, b, scale=None):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / (np.abs(b).max() if scale is None else scale)


@pytest.mark.parametrize("hexes", [True, False], ids=["Q2-hex", "P2-tet"])
def test_box_mass_centre_and_inertia_match_closed_forms(hexes, hex_box):
    eb = hex_box[0] if hexes else elastic_body(_body(False, 0.04), degree=2, materials="E=210e9,nu=0.3,rho=7850")
    M = hex_box[2] if hexes else assemble_mass(eb)
    empty = ModeSet((), (), np.zeros(0), ())
    inv = floating_frame_invariants(eb, empty, M, M)
    assert abs(inv.mass / MASS - 1) < RTOL, inv.mass
    assert _rel(inv.first_moment, S_REF) < RTOL and _rel(inv.centre_of_mass, [A / 2, B / 2, C / 2]) < RTOL
    assert _rel(inv.inertia, I_REF) < RTOL, inv.inertia - I_REF
    # The same from the consistent M and the nodal positions (Exudyn's Mtt, chiU, inertiaLocal).
    assert _rel(inv.nodal_mass_matrix, MASS * np.eye(3)) < RTOL
    assert _rel(inv.nodal_first_moment, S_REF) < RTOL and _rel(inv.nodal_inertia, I_REF) < RTOL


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
    """
    eb, K, M = hex_box
    inv = floating_frame_invariants(eb, _rigid_fields(eb, M), M, K)
    E = np.eye(3)
    m, S, I = MASS, S_REF, I_REF
    scale_t, scale_r, scale_i = m, m * C, m * C * C  # size of each kind of term (kg, kg·m, kg·m²)
    for i in range(3):
        e, Om = E[i], skew(E[i])
        assert _rel(inv.translational_coupling[:, i], m * e, scale_t) < RTOL
        assert _rel(inv.translational_coupling[:, 3 + i], np.cross(e, S), scale_r) < RTOL
        assert _rel(inv.rotational_coupling[:, i], -np.cross(S, e), scale_r) < RTOL
        assert _rel(inv.rotational_coupling[:, 3 + i], -I @ e, scale_i) < RTOL
        assert _rel(inv.inertia_first_order[i], 2 * (S @ e) * E - np.outer(S, e) - np.outer(e, S), scale_r) < RTOL
        assert _rel(inv.inertia_first_order[3 + i], Om @ I - I @ Om, scale_i) < RTOL
        assert _rel(inv.phit_m_psi_tilde[:, 3 * i: 3 * i + 3], m * Om, scale_t) < RTOL
        assert _rel(inv.phit_m_psi_tilde[:, 9 + 3 * i: 12 + 3 * i], skew(np.cross(e, S)), scale_r) < RTOL
        assert _rel(inv.xref_tilde_m_psi_tilde[:, 3 * i: 3 * i + 3], (S @ e) * E - np.outer(e, S), scale_r) < RTOL
        for k in range(3):
            assert _rel(inv.psi_tilde_m_psi[3 * i: 3 * i + 3, k], -m * np.cross(e, E[k]), scale_t) < RTOL
            block = inv.psi_tilde_m_psi_tilde[3 * i: 3 * i + 3, 3 * k: 3 * k + 3]
            assert _rel(block, m * ((i == k) * E - np.outer(E[k], e)), scale_t) < RTOL


def test_buckens_frame_elastic_modes_have_no_coupling(elastic):
    """Free-free eigenmodes, rigid modes deflated: ∫ρ φ dV = 0 and ∫ρ x × φ dV = 0.

    Normalisation: |C_t,ij| / (√m ‖φ_j‖_M) and |C_r,ij| / (√(x̃ᵀMx̃)_ii ‖φ_j‖_M), each a cosine in the
    M inner product (Cauchy–Schwarz bound 1), so 1e-10 means orthogonal to 1e-10 whatever the scaling.
    """
    modes, inv = elastic
    ct, cr = frame_coupling(inv)
    assert ct < 1e-10 and cr < 1e-10, (ct, cr)
    # ... while the elastic modes do carry inertia terms (so the test is not vacuous).
    assert np.abs(inv.inertia_first_order).max() > 1e-3 * np.sqrt(MASS) * C


def test_modal_mass_and_stiffness(elastic):
    modes, inv = elastic
    omega2 = (2 * np.pi * modes.frequencies_hz) ** 2
    assert _rel(inv.modal_mass, np.eye(6), 1.0) < 1e-10
    assert _rel(inv.modal_stiffness, np.diag(omega2), omega2.max()) < 1e-10
    # The UFL functionals (reference/inertia_forms.py) give the same couplings and first-order terms.
    assert max(inv.consistency.values()) < 1e-12, inv.consistency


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
    """Ψ̃ᵀMΨ, Ψ̃ᵀMΨ̃, Φ_tᵀMΨ̃, x̃ᵀMΨ̃ of elastic modes vs dense matrices built as Exudyn builds them."""
    eb, K, M = hex_box
    modes, inv = elastic
    n = M.getSize()[0]
    Md = _dense(M, n)
    Psi = modes.local_array()
    X = eb.owned_node_coordinates().reshape(-1)
    Pt, Xt, Phit = _skew_stack(Psi), _skew_stack(X), np.kron(np.ones((n // 3, 1)), np.eye(3))
    scale = np.abs(Pt.T @ Md @ Pt).max()
    assert _rel(inv.psi_tilde_m_psi, Pt.T @ Md @ Psi, scale) < 1e-12
    assert _rel(inv.psi_tilde_m_psi_tilde, Pt.T @ Md @ Pt, scale) < 1e-12
    assert _rel(inv.phit_m_psi_tilde, Phit.T @ Md @ Pt, np.sqrt(MASS * scale)) < 1e-12
    assert _rel(inv.xref_tilde_m_psi_tilde, Xt.T @ Md @ Pt) < 1e-12
    assert _rel(inv.nodal_inertia, Xt.T @ Md @ Xt) < 1e-12


def test_damping_models(elastic):
    modes, inv = elastic
    Mr, Kr = inv.modal_mass, inv.modal_stiffness
    w = 2 * np.pi * modes.frequencies_hz
    # Rayleigh: each mode's ratio ζ_i = α/(2ω_i) + βω_i/2 (diagonal basis: D_ii / (2ω_i)).
    D = reduced_damping(Mr, Kr, "rayleigh", alpha=0.5, beta=1e-6)
    assert np.allclose(np.diag(D) / (2 * w), 0.5 / (2 * w) + 1e-6 * w / 2, rtol=1e-9)
    # Modal: ζ for every mode, also in a non-orthogonal basis T (D transforms as Tᵀ D T).
    T = np.eye(6) + 0.1 * np.random.default_rng(1).standard_normal((6, 6))
    Dm = reduced_damping(Mr, Kr, "modal", ratio=0.02)
    assert np.allclose(np.diag(Dm) / (2 * w), 0.02, rtol=1e-9)
    DT = reduced_damping(T.T @ Mr @ T, T.T @ Kr @ T, "modal", ratio=0.02)
    assert np.allclose(DT, T.T @ Dm @ T, rtol=0, atol=1e-9 * np.abs(DT).max())


def test_patch_weights_give_the_patch_mean(hex_box):
    """Σ w_k = 1 and Σ w_k x_k = the patch centroid (end1: z = C, centroid (A/2, B/2, C))."""
    eb, _, _ = hex_box
    nodes, w = patch_nodes(eb, "end1")
    comm = eb.mesh.comm
    first = eb.V.dofmap.index_map.local_range[0]
    X = eb.owned_node_coordinates()[nodes - first]
    assert np.allclose(X[:, 2], C)
    assert comm.allreduce(w.sum()) == pytest.approx(1.0, rel=1e-12)
    assert np.allclose(comm.allreduce(w @ X), [A / 2, B / 2, C], rtol=1e-12)


def test_cell_stress_of_a_uniform_strain(hex_box):
    """u = E x with a constant symmetric strain E: σ = λ tr(E) I + 2μ E in every cell (Hooke, closed form)."""
    eb, K, _ = hex_box
    E = np.array([[1.0, 0.2, -0.1], [0.2, -0.5, 0.3], [-0.1, 0.3, 0.25]]) * 1e-4
    v = K.createVecRight()
    v.setArray((eb.owned_node_coordinates() @ E.T).reshape(-1))
    sig = CellStress(eb)(v)
    nu, Y = 0.3, 210e9
    lam, mu = Y * nu / ((1 + nu) * (1 - 2 * nu)), Y / (2 * (1 + nu))
    ref = lam * np.trace(E) * np.eye(3) + 2 * mu * E
    voigt = np.array([ref[0, 0], ref[1, 1], ref[2, 2], ref[1, 2], ref[0, 2], ref[0, 1]])
    assert np.abs(sig - voigt).max() < 1e-9 * np.abs(voigt).max()
