"""Model C for the reduced body: reduced SVK internal force (K1, K2, K3) and static modal derivatives.

Bodies: the steel bar of tests/reduction/bodies.py (0.6 × 0.04 × 0.06 m, Q2 hexahedra,
6,405 DOFs) and the same section 1.0 m long (10,605 DOFs).

References:
* the full SVK operator (reference.hyperelastic.SVKOperator: UFL forms, assembled) for
  f_r(q) = Φᵀ f_int(Φq), the tangent and the energy. Both sides are the same quadrature of the
  same cubic polynomial summed in another order, so they agree to round-off, bounded entry by
  entry by :class:`_Rounding` (γ_n of the terms' magnitudes, the gradients' cancellation counted);
* the assembled quadratic force B(a, b) (reference.svk_expansion) for K2 and, through polarised
  differences of SVKOperator.internal_force, for B itself; central differences of the SVK tangent
  (exact for its quadratic dependence on u) for the modal derivatives' right-hand sides;
* Euler–Bernoulli beam theory with ε = u' + ½w'² for the cantilever: a unit tip deflection
  w = (3Lz² − z³)/(2L³) couples to the axial mode u = z/L with K2[a,t,t] = ½∫EA u'w'² dz =
  3EA/(5L²), and its static modal derivative shortens the tip by ∫w'² dz = 6/(5L). A solid
  differs from the beam by terms of relative order (w/L)² (shear deflection, the I/A terms of
  the bending strain, Poisson): the error must be below (w/L)² and fall at rate 2 in w/L.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from core.errors import InputError
from reduction.augment import augment
from reduction.body_file import parse_body_file
from reduction.eigenmodes import eigenmodes, rigid_body_modes
from reduction.frm import frequency_response_modes
from reduction.modal_data import read_modal_data, write_modal_data
from reduction.modal_derivatives import modal_derivatives
from reduction.modeset import ModeSet
from reduction.orthogonalise import gram, orthogonalise, orthonormality_errors
from reduction.reduce_body import reduce_body
from reduction.reduced_svk import reduced_svk
from reduction.static_modes import inertia_relief_modes, static_modes
from reduction.unit_loads import unit_loads
from reference.hyperelastic import SVKOperator
from reference.quadrature_gradients import QuadratureGradients
from reference.svk_expansion import QuadraticForce
from tests.conftest import run_python
from tests.reduction.bodies import bar
from tests.reduction.scales import (
    gram_bound,
    integral_bound,
    mass_min,
    node_max,
    orthonormal_set_bounds,
    rigid_gram_bound,
    row_terms,
)
from tests.tolerances import BACKWARD, SAFETY, cond, gamma, solve_bound

E, WIDTH, HEIGHT = 210e9, 0.04, 0.06
NU, RHO = 0.3, 7850.0
comm = MPI.COMM_WORLD
C0 = 3 * E * NU / ((1 + NU) * (1 - 2 * NU)) + E / (1 + NU)   # 3λ + 2μ: |C : A| <= C0 |A| (Frobenius)
GRAD_SUM = 37.5      # Σ_i |∇N_i(x)| <= 37.5/h for Q2 hexahedra of edges >= h (1D: Σ|N'| <= 8/h, Σ|N| <= 1.25)


def _abs(v):
    w = v.copy()
    w.abs()
    return w


def _cell_edge(eb) -> float:
    """Shortest cell edge of a structured box of Q2 hexahedra: twice the smallest node spacing."""
    x = eb.owned_node_coordinates()
    h = 2 * min(np.diff(np.unique(np.round(x[:, d], 9))).min() for d in range(3))
    return comm.allreduce(h, op=MPI.MIN)


class _Rounding:
    """Round-off bounds of the SVK force, tangent and energy of u = Φq, reduced and assembled.

    Both sides evaluate, at the same quadrature points, polynomials in the displacement gradient
    H = Σ q_i G_i (G_i = ∇φ_i). Majorants (Frobenius norms, h̄ = Σ |q_i||G_i| >= |H|, C0 = 3λ + 2μ):
        |P| <= (1 + h̄) C0 (h̄ + h̄²/2) =: P̄,   |∂P/∂H| <= C0 ((1 + h̄)² + h̄ + h̄²/2) =: C̄,
        |∂²P/∂H²| <= C0 (3 + 3h̄) =: C̄',   ψ <= C0 (h̄ + h̄²/2)²/2 =: ψ̄.
    Rounding enters (i) where a gradient is formed from nodal values, Σ_i u_i ∇N_i, cancelling down
    from |u|·Σ|∇N_i| <= g_u = max_node|u|·37.5/h: γ_40 g_u (27 nodes and the Jacobian); (ii) in
    an assembled entry, a sum over <= 8 cells of their points: γ(8·points + 40) of the same nodal
    sums; (iii) in projecting assembled vectors and matrices on Φ: γ_N |φ_a|ᵀ|f| (computed) and
    scales.gram_bound; (iv) in the reduced tensors' sums over all N_qp points and the m³ index
    triples of the contraction: γ(n_sum) of the exact terms' majorant. Entry a of the force
    (w: the quadrature weights, g_q = Σ|q_i| g_i):
        2γ(8·pts + 40) g_a Σ w P̄ + 2γ_40 g_q Σ w C̄ |G_a| + γ(n_sum) Σ w P̄ |G_a| + γ_N |φ_a|ᵀ|f|,
    the tangent entry (a, b):
        2γ(8·pts + 40) g_a g_b Σ w C̄ + 2γ_40 (g_a Σ w C̄|G_b| + g_b Σ w C̄|G_a| + g_q Σ w C̄'|G_a||G_b|)
        + γ(n_sum) Σ w C̄ |G_a||G_b| + gram_bound(K_T, Φ, Φ),
    and the energy 2γ_40 g_q Σ w P̄ + γ(n_sum) Σ w ψ̄. The gradients' cancellation (g ≈ 1e3 |G| for
    these smooth modes) makes the linear terms the sensitive ones: ~1e-7 of the force, ~1e-5 of
    the lowest tangent entry; a wrong K2 or K3 term is off by its share, 1e-2 and more.
    """

    def __init__(self, eb, vectors, K):
        self.qg = QuadratureGradients(eb)
        self.vectors = list(vectors)
        self.m = len(self.vectors)
        N = self.vectors[0].getSize()
        h = _cell_edge(eb)
        self.g = np.array([node_max(v) for v in self.vectors]) * GRAD_SUM / h
        self.n_points = comm.allreduce(self.qg.n_points)
        self.g40, self.gN = gamma(40), gamma(N + 1)
        self.g_asm = gamma(8 * self.qg.n_points_per_cell + 40)
        self.g_sum = gamma(self.n_points + self.m ** 3 + self.m ** 2 + self.m + 40)

    def sums(self, q):
        """Σ w of P̄, ψ̄, C̄ (scalars) and C̄|G_a|, P̄|G_a| (m,), C̄|G_a||G_b|, C̄'|G_a||G_b| (m, m) at u = Φq."""
        q = np.abs(np.asarray(q, dtype=float))
        out = dict(P=0.0, psi=0.0, C=0.0, CG=np.zeros(self.m), PG=np.zeros(self.m),
                   CGG=np.zeros((self.m, self.m)), dCGG=np.zeros((self.m, self.m)))
        for G, w, _, _ in self.qg.chunks(self.vectors):
            Gn = np.linalg.norm(G, axis=(2, 3))                    # (m, p)
            hb = q @ Gn
            eb = hb + hb ** 2 / 2
            P, Cb, dC, psi = (1 + hb) * C0 * eb, C0 * ((1 + hb) ** 2 + eb), C0 * (3 + 3 * hb), C0 * eb ** 2 / 2
            out["P"] += w @ P
            out["psi"] += w @ psi
            out["C"] += w @ Cb
            out["CG"] += Gn @ (w * Cb)
            out["PG"] += Gn @ (w * P)
            out["CGG"] += (Gn * (w * Cb)) @ Gn.T
            out["dCGG"] += (Gn * (w * dC)) @ Gn.T
        return {k: comm.allreduce(v) for k, v in out.items()}

    def force(self, q, f):
        """f: the assembled force vector f_int(Φq) whose projection is compared."""
        s, gq = self.sums(q), np.abs(q) @ self.g
        af = f.copy()
        af.abs()
        projection = self.gN * np.array([_abs(v).dot(af) for v in self.vectors])
        return 2 * self.g_asm * self.g * s["P"] + 2 * self.g40 * gq * s["CG"] + self.g_sum * s["PG"] + projection

    def tangent(self, q, KT):
        """KT: the assembled tangent K_T(Φq) whose projection ΦᵀK_TΦ is compared."""
        s, gq, g = self.sums(q), np.abs(q) @ self.g, self.g
        return (2 * self.g_asm * np.outer(g, g) * s["C"] + 2 * self.g40 * (np.outer(g, s["CG"]) + np.outer(s["CG"], g))
                + 2 * self.g40 * gq * s["dCGG"] + self.g_sum * s["CGG"] + gram_bound(KT, self.vectors, self.vectors))

    def energy(self, q):
        s, gq = self.sums(q), np.abs(q) @ self.g
        return 2 * self.g40 * gq * s["P"] + self.g_sum * s["psi"]


@pytest.fixture(scope="module")
def body():
    return bar()


@pytest.fixture(scope="module")
def basis(body):
    """4 free-free eigenmodes and the inertia-relief mode of an axial tip load (bending and stretching)."""
    em = eigenmodes(body.K, body.M, 4, free=True, coords=body.coords)
    ir = inertia_relief_modes(body.K, body.M, unit_loads({"end1": body.interfaces["end1"]}, ("Fz",)),
                              coords=body.coords)
    v = ir.vectors[0]
    v.scale(1.0 / math.sqrt(ModeSet((v,), ("static",), [np.nan], ("v",)).project(body.M)[0, 0]))  # φᵀMφ = 1 as em
    return em.concat(ir)


@pytest.fixture(scope="module")
def reduced(body, basis):
    return reduced_svk(QuadratureGradients(body.eb), basis.vectors, comm)


def _rel(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


def _within(a, b, bound):
    """(all |a − b| <= bound, largest ratio |a − b| / bound)."""
    d = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    bound = np.broadcast_to(np.asarray(bound, dtype=float), d.shape)
    return bool(np.all(d <= bound)), float((d / bound).max(initial=0.0))


@pytest.mark.roundoff
def test_reduced_force_tangent_energy_are_the_projected_full_svk(body, basis, reduced):
    op = SVKOperator(body.eb)
    rng = np.random.default_rng(7)
    shape_max = max(v.norm(PETSc.NormType.NORM_INFINITY) for v in basis.vectors)
    rounding = _Rounding(body.eb, basis.vectors, body.K)
    m = len(basis)
    # Straight cells: both rules are exact for K; bounds: _Rounding, entry by entry.
    ok, ratio = _within(reduced.k1, basis.project(body.K), rounding.tangent(np.zeros(m), body.K))
    assert ok, ratio
    for u_over_l in (0.01, 0.1, 0.5):
        q = rng.standard_normal(len(basis))
        q *= u_over_l * body.length / (np.abs(q).sum() * shape_max)      # max |Φq| <= u_over_l · L
        u = basis.combine(q)
        f_vec, KT = op.internal_force(u), op.tangent(u)
        full = basis.dot(f_vec)
        f = reduced.internal_force(q)
        shares = (np.abs(reduced.quadratic(q)).max() / np.abs(full).max(),
                  np.abs(reduced.cubic(q)).max() / np.abs(full).max())
        checks = {"force": (f, full, rounding.force(q, f_vec)),
                  "tangent": (reduced.tangent(q), basis.project(KT), rounding.tangent(q, KT)),
                  "energy": (reduced.energy(q), op.energy(u), rounding.energy(q))}
        ratios = {}
        for name, (got, ref, bound) in checks.items():
            ok, ratios[name] = _within(got, ref, bound)
            assert ok, (u_over_l, name, ratios[name])
        print(f"|u|/L <= {u_over_l}: K2, K3 shares {shares[0]:.2e}, {shares[1]:.2e}; errors force {_rel(f, full):.1e}, "
              f"tangent {_rel(*checks['tangent'][:2]):.1e}, energy {_rel(*checks['energy'][:2]):.1e}; "
              f"largest error / bound {max(ratios.values()):.1e}")
    assert min(shares) > 1e-2, shares       # at |u| = L/2 both nonlinear terms matter: not vacuous


def _quadratic_bounds(rounding):
    """Bounds of A[a, i, j] = φ_aᵀB(φ_i, φ_j) (assembled, projected) and of its reduced twin K2 (m, m, m).

    B's integrand, the quadratic part of P, is <= 1.5 C0 |G_i||G_j| (H C:ε + C:½HᵀH, symmetrised). As in
    _Rounding: the assembled entries and their projection γ(n_asm) g_a Σw B̄_ij; the gradients G_i, G_j
    formed from nodal values γ_40 Σw 1.5C0 (g_i|G_j| + |G_i|g_j)|G_a| (either side); the reduced side's
    G_a γ_40 g_a Σw B̄_ij and its sums γ(n_sum) Σw B̄_ij|G_a|. Returns (assembled side, both sides).
    """
    m, g = rounding.m, rounding.g
    GG, GGG = np.zeros((m, m)), np.zeros((m, m, m))
    for G, w, _, _ in rounding.qg.chunks(rounding.vectors):
        Gn = np.linalg.norm(G, axis=(2, 3))
        GG += (Gn * w) @ Gn.T
        GGG += np.einsum("ap,ip,jp,p->aij", Gn, Gn, Gn, w)
    GG, GGG = comm.allreduce(GG), comm.allreduce(GGG)
    c = 1.5 * C0
    grad = rounding.g40 * c * (np.einsum("i,aj->aij", g, GG) + np.einsum("j,ai->aij", g, GG))
    assembled = rounding.g_asm * c * np.einsum("a,ij->aij", g, GG) + grad
    both = assembled + grad + rounding.g40 * c * np.einsum("a,ij->aij", g, GG) + rounding.g_sum * c * GGG
    return assembled, both


@pytest.mark.roundoff
def test_k2_is_the_assembled_quadratic_force_and_derives_from_an_energy(body, basis, reduced):
    B = QuadraticForce(body.eb)
    m = len(basis)
    A = np.empty((m, m, m))                  # A[a, i, j] = φ_aᵀ B(φ_i, φ_j), not symmetrised
    for i in range(m):
        for j in range(i, m):
            A[:, i, j] = A[:, j, i] = basis.dot(B(basis.vectors[i], basis.vectors[j]))
    scale = np.abs(A).max()
    print("K2 vs assembled B:", np.abs(reduced.k2 - A).max() / scale,
          "; A[a,i,j] − A[i,a,j]:", np.abs(A - A.transpose(1, 0, 2)).max() / scale)
    assembled, both = _quadratic_bounds(_Rounding(body.eb, basis.vectors, body.K))
    ok, ratio = _within(reduced.k2, A, both)
    assert ok, ratio
    ok, ratio = _within(A, A.transpose(1, 0, 2), assembled + assembled.transpose(1, 0, 2))   # f_int = ∂W/∂u
    assert ok, ratio
    rng = np.random.default_rng(3)
    for _ in range(5):                       # q · K3(q, q, q) = ½ ∫ HᵀH : C : HᵀH >= 0
        q = rng.standard_normal(m)
        assert q @ reduced.cubic(q) > 0.0


def _entry_bound(rounding, q, extra=0.0):
    """Largest round-off of an entry of the assembled force f(Φq) (N): an entry sums over the <= 8 cells
    of its node, each Σ_points w P:∇N_i with |∇N_i| <= 37.5/h: γ(8·points + 40) of Σ w P̄ there, plus
    the gradient's own rounding γ_40 g_q Σ w C̄ there. extra: a per-point majorant added to P̄."""
    q = np.abs(np.asarray(q, dtype=float))
    gq = q @ rounding.g
    worst = 0.0
    pts = rounding.qg.n_points_per_cell
    for G, w, _, _ in rounding.qg.chunks(rounding.vectors):
        Gn = np.linalg.norm(G, axis=(2, 3))
        hb = q @ Gn
        eb = hb + hb ** 2 / 2
        P, Cb = (1 + hb) * C0 * eb + extra, C0 * ((1 + hb) ** 2 + eb)
        per_cell = (gamma(8 * pts + 40) * w * P + rounding.g40 * gq * w * Cb).reshape(-1, pts).sum(axis=1)
        worst = max(worst, float(per_cell.max(initial=0.0)))
    h = rounding.g[0] / (node_max(rounding.vectors[0]) * GRAD_SUM)
    return comm.allreduce(8 * worst * GRAD_SUM * h, op=MPI.MAX)


@pytest.mark.roundoff
def test_quadratic_force_is_the_polarised_svk_force(body, basis):
    op, B = SVKOperator(body.eb), QuadraticForce(body.eb)
    a, b = basis.vectors[0], basis.vectors[4]

    def quad(u):                             # Q(u) = ½ (f(u) + f(−u)): the even (quadratic) part
        minus = u.copy()
        minus.scale(-1.0)
        return op.internal_force(u).getArray() * 0.5 + op.internal_force(minus).getArray() * 0.5

    plus, minus = a.copy(), a.copy()
    plus.axpy(1.0, b)
    minus.axpy(-1.0, b)
    polarised = 0.25 * (quad(plus) - quad(minus))
    got = B(a, b).getArray()
    err = _rel(got, polarised)
    # ¼(Q(a+b) − Q(a−b)) adds four forces f(±(a ± b)) with weight ⅛ each (the linear and cubic parts
    # cancel, their rounding does not): <= ½ of the largest entry bound of one force at |q| = (1, 1), plus
    # B(a, b)'s own (_entry_bound with its integrand 1.5C0|G_a||G_b| for P̄). The linear part being 1/|u|
    # of the quadratic one at these amplitudes, a wrong B is caught at 1e-2 of the entries.
    rounding = _Rounding(body.eb, [a, b], body.K)
    bound = 0.5 * _entry_bound(rounding, [1.0, 1.0]) + _entry_bound(rounding, [1.0, 1.0])
    print("B(a, b) vs polarised SVK force:", err, "largest error / bound", np.abs(got - polarised).max() / bound)
    assert np.abs(got - polarised).max() <= bound, (np.abs(got - polarised).max() / bound)


def _cantilever(length):
    """Static tip modes of the bar held at end0 (rigid fit Bᵀu = 0): unit tip deflection (x) and stretch (z).

    Also the round-off bounds of the test (see there): the relative one of θ's tip stretch against
    −2K2[a,t,t]/K1[a,a], and the absolute one of K2[t,t,t].
    """
    b = bar(length=length, width=WIDTH, height=HEIGHT)
    C = list(b.interfaces["end0"].columns)
    tip = b.interfaces["end1"]
    sm = static_modes(b.K, unit_loads({"end1": tip}, ("Fx", "Fz")), constraints=C)
    vt, va = sm.vectors
    vt.scale(1.0 / tip.motion(vt)[0])
    va.scale(1.0 / tip.motion(va)[2])
    basis = ModeSet((vt, va), ("static", "static"), np.full(2, np.nan), ("tip x", "tip z"))
    red = reduced_svk(QuadratureGradients(b.eb), basis.vectors, comm)
    md = modal_derivatives(b.K, b.M, basis.subset([0]), QuadraticForce(b.eb), free=False, constraints=C)
    assert md.provenance["modal_derivatives"]["factorisations"] == 1
    theta = md.vectors[0]
    shortening = tip.motion(theta)[2]
    # Exactly, K va = c_z/δ and K θ = −2B(vt, vt), so c_zᵀθ = −2δ vaᵀB(vt, vt) = −2 K2[a,t,t]/K1[a,a]
    # (K1[a,a] = vaᵀK va = 1/δ). Rounded: θ's solve error δθ = −K⁻¹δK θ moves c_zᵀθ by δ·vaᵀδKθ, at most
    # BACKWARD‖K‖_∞‖va‖‖θ‖ relative to vaᵀKθ (the adjoint of the functional is va itself: no κ); va's own
    # solve error enters the same way (and, through δ, as ‖va‖²/vaᵀK va; K1[a,a] is stationary in it);
    # SAFETY for the Schur step of the held interface. Plus the rounding of K2[a,t,t], K1[a,a] and of the
    # assembled B(vt, vt) (_quadratic_bounds, _Rounding).
    Kt = b.K.createVecLeft()
    b.K.mult(theta, Kt)
    k_inf = b.K.norm(PETSc.NormType.INFINITY)
    solve = SAFETY * BACKWARD * k_inf * (2 * va.norm() * theta.norm() / abs(va.dot(Kt))
                                         + va.norm() ** 2 / abs(red.k1[1, 1]))
    rounding = _Rounding(b.eb, basis.vectors, b.K)
    _, k2_bound = _quadratic_bounds(rounding)
    k1_bound = rounding.tangent(np.zeros(2), b.K)
    rel = solve + 2 * k2_bound[1, 0, 0] / abs(red.k2[1, 0, 0]) + k1_bound[1, 1] / abs(red.k1[1, 1])
    return red, shortening, rel, SAFETY * k2_bound[0, 0, 0]


@pytest.mark.roundoff
def test_cantilever_axial_coupling_and_shortening_vs_beam_theory():
    errs, ratios = [], []
    for length in (0.6, 1.0):
        red, shortening, rel, k2_ttt = _cantilever(length)
        k2_beam = 3.0 * E * WIDTH * HEIGHT / (5.0 * length ** 2)
        err = red.k2[1, 0, 0] / k2_beam - 1.0
        err_md = shortening / (-6.0 / (5.0 * length)) - 1.0
        print(f"L = {length}: K2[a,t,t] = {red.k2[1, 0, 0]:.6e} (beam {k2_beam:.6e}, {err:+.2e}); "
              f"θ_tt tip uz = {shortening:.6f} (beam {-6 / (5 * length):.6f}, {err_md:+.2e}); (w/L)² = "
              f"{(WIDTH / length) ** 2:.1e}; round-off bounds {rel:.1e}, K2[t,t,t] {k2_ttt / red.k2[1, 0, 0]:.1e}")
        assert abs(err) < (WIDTH / length) ** 2           # theory: a solid differs from the beam by O((w/L)²)
        # Kψ_a = p_a/δ with δ = 1/K1[a,a]: θ's tip stretch is −2 K2[a,t,t]/K1[a,a] exactly (two code paths);
        # rel: _cantilever's round-off bound (~1e-8), far below the beam's 1e-4 the test measures.
        assert shortening == pytest.approx(-2.0 * red.k2[1, 0, 0] / red.k1[1, 1], rel=rel, abs=0)
        # No w² in the bending force: K2[t,t,t] is an odd integral over the mirror-symmetric section, zero
        # but for rounding (its bound; SAFETY for the ε-asymmetry of the mesh nodes, a backward error of
        # the same size) — a beam with a w² term would have K2[t,t,t] ~ K2[a,t,t].
        assert abs(red.k2[0, 0, 0]) <= k2_ttt, (red.k2[0, 0, 0], k2_ttt)
        errs.append(abs(err))
        ratios.append(WIDTH / length)
    rate = math.log(errs[0] / errs[1]) / math.log(ratios[0] / ratios[1])
    print(f"rate of the beam-theory difference in w/L: {rate:.3f}")
    assert 1.8 < rate < 2.2, rate                         # theory: the (w/L)² difference


@pytest.mark.roundoff
def test_free_modal_derivatives_inertia_relief_symmetric_and_exact(body):
    em = eigenmodes(body.K, body.M, 3, free=True, coords=body.coords)
    rigid = rigid_body_modes(body.M, body.coords, K=body.K)
    B = QuadraticForce(body.eb)
    md = modal_derivatives(body.K, body.M, em, B, free=True, rigid=rigid)
    assert len(md) == 6 and set(md.kinds) == {"modal_derivative"}
    assert md.provenance["modal_derivatives"]["factorisations"] == 1
    op = SVKOperator(body.eb)
    eps = 1e-2                               # K_T(±εφ) = K ± 2εB(φ, ·) + 3ε²C(φ, φ, ·): the difference is exact

    def dK(j):
        plus, minus = em.vectors[j].copy(), em.vectors[j].copy()
        plus.scale(eps)
        minus.scale(-eps)
        D = op.tangent(plus)
        D.axpy(-1.0, op.tangent(minus))
        D.scale(1.0 / (2 * eps))
        return D

    # Round-off, entry by entry (the largest over the nodes: <= 8 cells of a node, |∇N| <= 37.5/h):
    # K_T(±εφ_j)φ_i rounds its assembly and product to γ(k + 8·pts + 40) g_i Σ w C̄ and its gradient
    # ±εG_j to γ_40 ε g_j Σ w C̄' g_i; the difference divides both by ε (the cancellation the
    # difference quotient costs). B(φ_i, φ_j) rounds like a force (_entry_bound with 1.5C0|G_i||G_j|).
    rounding = _Rounding(body.eb, em.vectors, body.K)
    pts, n = rounding.qg.n_points_per_cell, body.K.getSize()[0]
    h = _cell_edge(body.eb)
    cell_C, cell_dC, cell_B = 0.0, 0.0, np.zeros((3, 3))
    for G, w, _, _ in rounding.qg.chunks(em.vectors):
        Gn = np.linalg.norm(G, axis=(2, 3))
        for j in range(3):
            hb = eps * Gn[j]
            cell_C = max(cell_C, float((w * C0 * ((1 + hb) ** 2 + hb + hb ** 2 / 2)).reshape(-1, pts).sum(axis=1).max()))
            cell_dC = max(cell_dC, float((w * C0 * (3 + 3 * hb)).reshape(-1, pts).sum(axis=1).max()))
        for i in range(3):
            for j in range(3):
                cell_B[i, j] = max(cell_B[i, j], float((w * 1.5 * C0 * (
                    gamma(8 * pts + 40) * Gn[i] * Gn[j] + rounding.g40 * (rounding.g[i] * Gn[j] + Gn[i] * rounding.g[j]))
                ).reshape(-1, pts).sum(axis=1).max()))
    node = 8 * GRAD_SUM / h
    g = rounding.g

    def fd_bound(i, j):
        return node * (gamma(row_terms(body.K) + 8 * pts + 40) * g[i] * cell_C
                       + rounding.g40 * eps * g[j] * g[i] * cell_dC) / eps

    dKs = [dK(j) for j in range(3)]
    mv, r, y = body.M.createVecLeft(), body.K.createVecLeft(), body.K.createVecLeft()
    mass, E_r = RHO * body.width * body.height * body.length, None
    E_r = rigid_gram_bound(body.M, body.coords, rigid, mass)
    rmax = np.array([node_max(rv) for rv in rigid.vectors])
    k_inf = body.K.norm(PETSc.NormType.INFINITY)
    worst = dict.fromkeys(("second method", "symmetry", "R^T M theta", "relief equation"), 0.0)
    for n_pair, (i, j) in enumerate(md.provenance["modal_derivatives"]["pairs"]):
        theta = md.vectors[n_pair]
        rhs = B(em.vectors[i], em.vectors[j])
        rhs.scale(-2.0)
        scale = rhs.norm(PETSc.NormType.INFINITY)
        dKs[j].mult(em.vectors[i], y)        # (∂K/∂q_j) φ_i, second method
        y.scale(-1.0)
        ratio = np.abs(y.getArray() - rhs.getArray()).max() / (fd_bound(j, i) + 2 * node * cell_B[i, j])
        worst["second method"] = max(worst["second method"], ratio)
        dKs[i].mult(em.vectors[j], r)        # (∂K/∂q_i) φ_j: static derivatives are symmetric
        r.scale(-1.0)
        worst["symmetry"] = max(worst["symmetry"],
                                np.abs(r.getArray() - y.getArray()).max() / (fd_bound(i, j) + fd_bound(j, i)))
        body.M.mult(theta, mv)
        # Buckens: RᵀMθ = 0 after θ's projection: 3 integral_bound (coefficient, update, measurement).
        buckens = 3 * np.array([integral_bound(body.M, mass, rm, node_max(theta), assembly=False) for rm in rmax])
        worst["R^T M theta"] = max(worst["R^T M theta"], (np.abs(rigid.dot(mv)) / buckens).max())
        # K θ = (I − M R Rᵀ) p: the inertia-relief equation. Its residual: the solve's backward error
        # BACKWARD‖K‖_∞‖θ‖_∞ (θ's rigid part, removed after the solve, at most ‖θ‖ again: SAFETY), K's
        # product γ_k‖K‖_∞‖θ‖_∞, and the relieved load's own rounding, computed here and in the solver:
        # 2(E|Rᵀp| max|M r| + γ_{N+k}(|p| + Σ|r·p| max|M r|)) — no κ: a residual. ~1e-12 of ‖p‖.
        coefficients = rigid.dot(rhs)
        mr_max = []
        for c, rv in zip(coefficients, rigid.vectors):
            body.M.mult(rv, mv)
            mr_max.append(mv.norm(PETSc.NormType.INFINITY))
            rhs.axpy(-c, mv)
        mr_max = np.array(mr_max)
        body.K.mult(theta, r)
        relief = (SAFETY * BACKWARD * k_inf * theta.norm(PETSc.NormType.INFINITY)
                  + 2 * ((E_r @ np.abs(coefficients)) @ mr_max
                         + gamma(n + row_terms(body.M)) * (scale + np.abs(coefficients) @ mr_max)))
        worst["relief equation"] = max(worst["relief equation"],
                                       np.abs(r.getArray() - rhs.getArray()).max() / relief)
    print("free modal derivatives, largest error / its bound:", worst)
    assert max(worst.values()) <= 1.0, worst


@pytest.mark.roundoff
def test_augment_keeps_eigenmodes_spans_the_extras_and_drops_duplicates(body):
    em = eigenmodes(body.K, body.M, 3, free=True, coords=body.coords, rigid=True)
    fr = frequency_response_modes(body.K, body.M, unit_loads({"end1": body.interfaces["end1"]}),
                                  free=True, first_hz=em.frequencies_hz[6])
    base, _ = orthogonalise(em.concat(fr), body.K, body.M)
    md = modal_derivatives(body.K, body.M, em.of_kind("eigen").subset([0, 1]), QuadraticForce(body.eb),
                           free=True, coords=body.coords)
    twice = md.concat(md.subset([0]))                     # θ_00 again: dependent
    out, dropped = augment(base, twice, body.K, body.M)
    assert len(dropped) == 1 and "dependent" in dropped[0].reason
    assert out.kinds.count("modal_derivative") == 3 and out.kinds.count("frm") == 3
    m_err, k_err = orthonormality_errors(out, body.K, body.M)
    print(f"augment: max |ΦᵀMΦ − I| {m_err:.1e}, offdiag ΦᵀKΦ {k_err:.1e}")
    # Bounds as for orthogonalise: scales.orthonormal_set_bounds.
    mass = RHO * body.width * body.height * body.length
    Mb, Kb = orthonormal_set_bounds(body.K, body.M, out, mass, em.provenance["eigen"]["max_residual"])
    H = gram(list(out.vectors), body.K)
    off = ~np.eye(len(out), dtype=bool)
    assert m_err <= Mb.max() and k_err <= (Kb[off] / np.abs(H).max()).max(), (m_err, k_err)
    for i in range(9):                                    # rigid and eigen vectors passed through untouched
        assert out.vectors[i].equal(base.vectors[i])
    G = gram(list(out.vectors), body.M)                   # every extra lies in the span (M-projection)
    # v − Φ G⁻¹ΦᵀMv vanishes but for the rounding of v's own orthogonalisation (its component outside
    # the span is what that rounding left: SAFETY integral_bound of v/‖v‖_M), this projection's products
    # and the solve with G (κ(G) ≈ 1): in the M-norm, relative; Euclidean: × √κ(M) (λ_max(M) <= ‖M‖_∞).
    mv = body.M.createVecLeft()
    sqrt_kappa_m = math.sqrt(body.M.norm(PETSc.NormType.INFINITY) / mass_min(body.M))
    for v in md.vectors:
        body.M.mult(v, mv)
        vm = math.sqrt(v.dot(mv))
        c = np.linalg.solve(G, out.dot(mv))
        left = out.combine(c)
        left.axpy(-1.0, v)
        rel = (2 * SAFETY * integral_bound(body.M, mass, node_max(v) / vm, max(node_max(u) for u in out.vectors),
                                           assembly=False)
               + solve_bound(cond(G)))
        assert left.norm() <= sqrt_kappa_m * rel * v.norm(), left.norm() / (sqrt_kappa_m * rel * v.norm())


def _bar_body(**extra_modes):
    raw = {
        "title": "model C test bar",
        "mesh": {"builder": "bar", "params": {"length": 0.4, "width": 0.05, "height": 0.03}, "size": 0.025,
                 "hex": True, "order": 1},
        "materials": {"steel": "E=210e9,nu=0.3,rho=7850"},
        "interfaces": {"root": {"surface": "end0"}, "tip": {"surface": "end1", "carries": "forces"}},
        "modes": {"eigen": 3, "frm": ["tip"], "omega0": "half-first", **extra_modes},
        "options": {"second_order": True},
    }
    return parse_body_file(raw, source="bar.toml")


@pytest.mark.roundoff
def test_nomo_reduce_writes_second_order_tensors_and_modal_derivatives(tmp_path):
    red = reduce_body(_bar_body(modal_derivatives=2), MPI.COMM_WORLD)
    kinds = [f["kind"] for f in red.summary["frequencies_hz"]]
    assert kinds.count("modal_derivative") == 3, kinds       # θ11, θ12, θ22 of the first two eigenmodes
    assert any("modal derivatives" in s for s in red.summary["recipe_steps"])
    assert "second_order" in red.timings and "modal_derivatives" in red.timings
    m = len(kinds)
    assert red.summary["datasets"]["/second_order/k2"] == [m] * 3
    assert red.summary["datasets"]["/second_order/k3"] == [m] * 4
    if comm.rank != 0:
        return
    data = red.data
    path = str(tmp_path / "bar.h5")
    write_modal_data(path, data)
    back = read_modal_data(path)
    for key in ("/second_order/k2", "/second_order/k3"):
        assert np.array_equal(back[key], data[key])
    # K1 of the SVK quadrature against /reduced/stiffness (max-normalised): _Rounding's K1 bound (the
    # straight cells make both rules exact for K).
    rounding = _Rounding(red.model.eb, red.modes.vectors, red.model.K)
    stiffness = back["/reduced/stiffness"]
    k1_bound = rounding.tangent(np.zeros(m), red.model.K)
    assert back.attr("/second_order", "k1_relative_difference") <= k1_bound.max() / np.abs(stiffness).max()
    # The file's model C against the full SVK force on the pipeline's modes: _Rounding's force bound, plus
    # the stored stiffness (an assembled projection) in place of K1: its bound times |q|.
    q = np.linspace(-1.0, 1.0, m) * 0.02 * 0.4 / max(v.norm(PETSc.NormType.NORM_INFINITY) for v in red.modes.vectors)
    u = red.modes.combine(q)
    f_vec = SVKOperator(red.model.eb).internal_force(u)
    full = red.modes.dot(f_vec)
    k2, k3 = back["/second_order/k2"], back["/second_order/k3"]
    f = (stiffness @ q + np.einsum("aij,i,j->a", k2, q, q)
         + np.einsum("aijk,i,j,k->a", k3, q, q, q))
    ok, ratio = _within(f, full, rounding.force(q, f_vec) + k1_bound @ np.abs(q))
    assert ok, ratio


@pytest.mark.parametrize("change, words", [
    ({"options": {"second_order": "yes"}}, "options.second_order = 'yes'"),
    ({"modes": {"eigen": 3, "modal_derivatives": 4}}, "modes.modal_derivatives = 4"),
    ({"modes": {"eigen": 3, "modal_derivatives": -1}}, "from 0 to modes.eigen = 3"),
    ({"modes": {"recipe": "F", "omega_a_hz": 50.0, "modal_derivatives": 2}}, "recipe = \"F\""),
])
def test_body_file_model_c_errors_name_the_key(change, words):
    raw = {
        "mesh": {"builder": "bar"},
        "interfaces": {"root": {"surface": "end0"}, "tip": {"surface": "end1"}},
        "modes": {"eigen": 3},
    }
    raw.update(change)
    with pytest.raises(InputError) as exc:
        parse_body_file(raw, source="b.toml")
    assert words in str(exc.value), str(exc.value)


SNIPPET = """
import json, math, numpy as np
from mpi4py import MPI
from reduction.modal_derivatives import modal_derivatives
from reduction.reduced_svk import reduced_svk
from reduction.static_modes import inertia_relief_modes
from reduction.unit_loads import unit_loads
from reference.quadrature_gradients import QuadratureGradients
from reference.svk_expansion import QuadraticForce
from reduction.eigenmodes import eigenmodes
from tests.reduction.bodies import bar
from tests.reduction.scales import omega_max_sq
b = bar()
loads = unit_loads({"end1": b.interfaces["end1"]}, ("Fx", "Fy", "Fz"))
ir = inertia_relief_modes(b.K, b.M, loads, coords=b.coords)
red = reduced_svk(QuadratureGradients(b.eb), ir.vectors, MPI.COMM_WORLD)
md = modal_derivatives(b.K, b.M, ir.subset([0, 1]), QuadraticForce(b.eb), free=True, coords=b.coords)
motion = [b.interfaces["end1"].motion(v).tolist() for v in md.vectors]
# κ of the inertia-relief solves: ω_max² over the lowest elastic ω₁² of the free bar.
w1sq = (2 * math.pi * eigenmodes(b.K, b.M, 1, free=True, coords=b.coords).frequencies_hz[0]) ** 2
kappa = omega_max_sq(b.K, b.M) / w1sq              # collective: on every rank
if MPI.COMM_WORLD.rank == 0:
    print("RESULT" + json.dumps({"k2": red.k2.tolist(), "k3": red.k3.tolist(), "motion": motion, "kappa": kappa}))
"""


def _result(out: str) -> dict:
    line = [s for s in out.splitlines() if s.startswith("RESULT")][-1]
    return {k: np.array(v) for k, v in json.loads(line[len("RESULT"):]).items()}


@pytest.mark.skipif(comm.size > 1, reason="compares a serial run with a 2-rank one")
@pytest.mark.roundoff
def test_second_order_terms_same_on_1_and_2_ranks():
    """The same computation on another partition: each run within its round-off of the exact values.

    The inertia-relief vectors are solves with κ = ω_max²/ω₁² (their 3-2-1 support's near-rigid
    directions are projected out): each within δ = solve_bound(κ) in the energy norm; K2 and K3 are
    3- and 4-linear in them, the modal derivatives solve again with loads quadratic in them: relative
    changes <= 3δ, 4δ and 3δ, times SAFETY for the energy-norm to max-entry conversion; twice that for
    two runs. ~1e-5 here (κ = 7e5); a partition error changes them by O(1e-3) and more.
    """
    one, two = (_result(run_python(SNIPPET, ranks=r).stdout) for r in (1, 2))
    delta = solve_bound(float(one["kappa"]))
    for key, slots in (("k2", 3), ("k3", 4), ("motion", 3)):
        err = _rel(two[key], one[key])
        bound = 2 * slots * delta * SAFETY
        print(f"{key}: 1 vs 2 ranks {err:.1e} (bound {bound:.1e})")
        assert err <= bound, (key, err, bound)
