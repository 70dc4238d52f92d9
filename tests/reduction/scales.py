"""Scales and condition numbers of the reduction tests' quantities, for the bounds of tests/tolerances.py.

tests/tolerances.py turns a scale and a condition number into a round-off bound; this module
computes both from the matrices of the body under test (K, M: assembled, symmetric, N DOFs,
at most k entries in a row).

* :func:`form_bound` — a computed bilinear form uᵀAv (a Gram entry φ_iᵀMφ_j, a Rayleigh quotient
  φᵀKφ, a coupling tᵀMφ). y = Av sums k terms per row and uᵀy sums N, so for every summation
  order, with or without FMA (Higham, Lemma 3.3 and §3.5),

      |fl(uᵀAv) − uᵀAv| ≤ γ_k·|u|ᵀ|A||v| + γ_N·|u|ᵀ|Av|,    |u|ᵀ|A||v| ≤ ‖A‖_∞‖u‖₂‖v‖₂

  (Cauchy–Schwarz with ‖|A|‖₂ ≤ ‖A‖_∞ for symmetric A). The two terms are kept apart because
  Av cancels for the smooth vectors of a stiffness matrix: Kφ = ω²Mφ of a low mode is 10⁵ times
  smaller than |K||φ|, so its N-term sum is short of the γ_N·‖K‖_∞‖φ‖² a single γ_{N+k} would give.
* :func:`integral_bound` — the same for any ρ-weighted integral ∫ρ u·v dV of two fields, by UFL
  quadrature or as a Gram entry uᵀMv of nodal values (M consistent): a sum of at most
  n = N + k + c·125 + 10 terms (N DOFs; k entries in a row of M; an entry of M sums over <= c cells —
  8 on a structured hexahedral grid, the largest vertex valence on a tetrahedral one (:func:`cells_per_node`)
  — and <= 125 quadrature points, a degree-9 rule, more than UFL estimates for these integrands;
  ~10 products in a term) whose magnitudes add up to at most Λ²·m·max|u|·max|v|, because
  |u_h(x)| <= Λ·max_node |u| with Λ = max_x Σ_i |φ_i(x)| <= 2 (Q2 hexahedra: 1.25³ = 1.95; P2
  tetrahedra: 2, at the centroid) and m = ∫ρ dV. γ_n of that, for every summation order. Between
  two products with the same assembled M (``assembly=False``) the quadrature terms drop out.
* :func:`omega_max_sq` — ω_max², the largest eigenvalue of Kφ = λMφ (Lanczos on the pencil,
  relative accuracy 1e-3, raised by 1 % so that it bounds the exact value): the M-scaled norm
  ‖M^{-1/2}KM^{-1/2}‖ of the stiffness. A quantity of the lowest modes then has the condition
  number ω_max²/ω² — an eigenvalue ω² has the relative round-off eig_bound(ω_max², ω²), and a
  solve (K − ω₀²M)u = p the relative round-off solve_bound(ω_max²/min_i|ω_i² − ω₀²|). This is
  the closed form κ ≈ (ω_max/ω_min)² of a finite-element matrix (ω_max ≈ 13·c/h for Q2
  hexahedra of size h, c the wave speed), computed instead of estimated. For the steel bar of
  bodies.py (6,405 DOFs) it bounds the Euclidean condition number too: κ₂(K + 4π²M) = 1.4e11
  (extreme eigenvalues of the matrix itself) against ω_max²/4π² = 2.4e11.
* :func:`mass_min` — λ_min(M) (Lanczos, shift-and-invert; lowered by 1 %), which converts
  Euclidean residuals to the M-norm: ‖r‖_{M⁻¹} <= ‖r‖₂/√λ_min(M), ‖x‖₂ <= ‖x‖_M/√λ_min(M).
* :func:`rigid_gram_bound`, :func:`orthonormal_set_bounds` — the elementwise bounds of RᵀMR − I
  for reduction.eigenmodes.rigid_body_modes and of ΦᵀMΦ − I, ΦᵀKΦ for a set made by
  reduction.orthogonalise, from the steps that build them (see each).
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
from slepc4py import SLEPc

from tests.tolerances import EPS, SAFETY, gamma


def row_terms(A: PETSc.Mat) -> int:
    """k: the largest number of stored entries in a row of A (all ranks; cached on A)."""
    k = A.getAttr("test_row_terms")
    if k is None:
        ai = A.getValuesCSR()[0]
        k = A.getComm().tompi4py().allreduce(int(np.diff(ai).max()) if len(ai) > 1 else 0, op=MPI.MAX)
        A.setAttr("test_row_terms", k)
    return k


def _abs(v: PETSc.Vec) -> PETSc.Vec:
    w = v.copy()
    w.abs()
    return w


def form_bound(A: PETSc.Mat, u: PETSc.Vec, v: PETSc.Vec) -> float:
    """Rounding bound of a computed uᵀAv: γ_k‖A‖_∞‖u‖₂‖v‖₂ + γ_N |u|ᵀ|Av| (module text)."""
    N = A.getSize()[0]
    y = A.createVecLeft()
    A.mult(v, y)
    y.abs()
    return (gamma(row_terms(A) + 1) * A.norm(PETSc.NormType.INFINITY) * u.norm() * v.norm()
            + gamma(N + 1) * _abs(u).dot(y))


LEBESGUE = 2.0   # Λ = max_x Σ_i |φ_i(x)| of the Q2 hexahedron (1.95) and the P2 tetrahedron (2.0)


def integral_bound(M: PETSc.Mat, mass: float, u_max: float, v_max: float, assembly: bool = True,
                   cells: int = 8) -> float:
    """Rounding bound of ∫ρ u·v dV, max_node |u| = u_max, max_node |v| = v_max (module text), kg·[u]·[v].

    cells: the most cells an entry of M sums over (8 for the structured hexahedral bars here).
    """
    n = M.getSize()[0] + row_terms(M) + ((cells * 125 + 10) if assembly else 0)
    return gamma(n) * LEBESGUE ** 2 * mass * u_max * v_max


def cells_per_node(eb) -> int:
    """The largest number of cells around a vertex of the body's mesh (all ranks)."""
    topology = eb.mesh.topology
    topology.create_connectivity(0, topology.dim)
    offsets = topology.connectivity(0, topology.dim).offsets
    return MPI.COMM_WORLD.allreduce(int(np.diff(offsets).max()), op=MPI.MAX)


def node_max(v) -> float:
    """max over nodes of the length |v_node| of a node-major PETSc Vec or array (all ranks)."""
    a = v.getArray(readonly=True) if hasattr(v, "getArray") else np.asarray(v)
    local = float(np.linalg.norm(np.asarray(a).reshape(-1, 3), axis=1).max(initial=0.0))
    return MPI.COMM_WORLD.allreduce(local, op=MPI.MAX)


def gram_bound(A: PETSc.Mat, us, vs) -> np.ndarray:
    """(len(us), len(vs)) :func:`form_bound` of every entry of UᵀAV."""
    return np.array([[form_bound(A, u, v) for v in vs] for u in us]).reshape(len(us), len(vs))


def _extreme(A: PETSc.Mat, B, largest: bool) -> float:
    """Largest (or smallest) eigenvalue of A x = λ B x (B None: A x = λ x), relative accuracy 1e-3."""
    eps = SLEPc.EPS().create(A.getComm())
    try:
        eps.setOptionsPrefix("test_scales_")
        eps.setOperators(A, B) if B is not None else eps.setOperators(A)
        eps.setProblemType(SLEPc.EPS.ProblemType.GHEP if B is not None else SLEPc.EPS.ProblemType.HEP)
        eps.setDimensions(nev=1)
        eps.setTolerances(1e-3, 1000)
        st = eps.getST()
        if largest:
            eps.setWhichEigenpairs(SLEPc.EPS.Which.LARGEST_MAGNITUDE)
        else:
            eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
            eps.setTarget(0.0)
            st.setType(SLEPc.ST.Type.SINVERT)
        ksp = st.getKSP()                           # one Cholesky factorisation (of B, or of A for sinvert)
        ksp.setType("preonly")
        ksp.getPC().setType("cholesky")
        ksp.getPC().setFactorSolverType("mumps")
        eps.solve()
        if eps.getConverged() < 1:
            raise RuntimeError("extreme eigenvalue: Lanczos did not converge")
        return eps.getEigenvalue(0).real
    finally:
        eps.destroy()


def omega_max_sq(K: PETSc.Mat, M: PETSc.Mat) -> float:
    """Upper bound of the largest eigenvalue ω_max² of Kφ = λMφ, (rad/s)² (module text; cached on K)."""
    cached = K.getAttr("test_omega_max_sq")
    if cached is not None and cached[0] is M:
        return cached[1]
    value = 1.01 * _extreme(K, M, largest=True)
    K.setAttr("test_omega_max_sq", (M, value))
    return value


def mass_min(M: PETSc.Mat) -> float:
    """Lower bound of the smallest eigenvalue of M, kg (module text; cached on M)."""
    value = M.getAttr("test_mass_min")
    if value is None:
        value = 0.99 * _extreme(M, None, largest=False)
        M.setAttr("test_mass_min", value)
    return value


def rigid_gram_bound(M, coords, rig, mass):
    """Elementwise bound of |RᵀMR − I| for the rigid modes of rigid_body_modes (6 × 6), measured anew.

    r_i = t_i/√m̂ (m̂ = fl(t_xᵀMt_x)) and r_{3+k} = Σ_l a_lk (e_l × (x − ĉ))/√μ_k with (μ, a) = eigh(Ĵ),
    Ĵ the computed Gram of the three rotations about the computed centre ĉ. In exact arithmetic on these
    computed quantities (b(·,·): integral_bound with the same M, |e_l × (x − ĉ)| <= ρ_l from the axis):
      translations:  |t_iᵀMt_i/m̂ − 1| <= b(1, 1)/m;  t_iᵀMt_j = 0 (M does not couple components);
      t_iᵀM(e_l × (x − ĉ)) = (e_l × (S − mĉ))_i with |S − m ĉ| <= 2 b(1, |x|) + ε m|x| (ĉ = Ŝ/m̂);
      rotations:     |a_kᵀ J a_l − μ_k δ_kl| <= |a_k|ᵀ E |a_l| + 10 ε ‖Ĵ‖, E_pq = b(ρ_p, ρ_q);
    each divided by the normalisations (the 3-term combinations' own rounding is below E's), plus this
    measurement's own b(max|r_i|, max|r_j|). ~3e-11 for the rotation about the long axis, whose moment is
    1/70 of the others; a rigid mode not M-normalised or not about the centre of mass is off by O(1).
    """
    c = np.asarray(rig.provenance["centre_of_mass"])
    mu = np.asarray(rig.provenance["principal_moments"])
    axes = np.abs(np.asarray(rig.provenance["principal_axes"]))
    x = np.asarray(coords) - c
    comm = M.getComm().tompi4py()
    rho = np.array([comm.allreduce(float(np.linalg.norm(np.delete(x, k, axis=1), axis=1).max()), op=MPI.MAX)
                    for k in range(3)])
    xmax = comm.allreduce(float(np.linalg.norm(coords, axis=1).max()), op=MPI.MAX)

    def b(u, v):
        return integral_bound(M, mass, u, v, assembly=False)

    E = np.array([[b(rp, rq) for rq in rho] for rp in rho])
    out = np.zeros((6, 6))
    out[:3, :3] = np.eye(3) * b(1, 1) / mass
    shift = 2 * b(1, xmax) + EPS * mass * xmax
    out[:3, 3:] = (axes.sum(axis=0) * shift / np.sqrt(mass * mu))[None, :]
    out[3:, :3] = out[:3, 3:].T
    out[3:, 3:] = (axes.T @ E @ axes + 10 * EPS * mu.max()) / np.sqrt(np.outer(mu, mu))
    rmax = np.array([node_max(r) for r in rig.vectors])
    return out + b(1, 1) * np.outer(rmax, rmax)


def orthonormal_set_bounds(K: PETSc.Mat, M: PETSc.Mat, modes, mass: float, residual: float = 0.0):
    """(Mb, Kb): elementwise bounds of |ΦᵀMΦ − I| and of ΦᵀKΦ off its diagonal (on it: against the
    set's own ω̄², the Rayleigh quotients) for a set made by reduction.orthogonalise (or augment).

    ΦᵀMΦ: Gram–Schmidt twice per vector keeps orthogonality at the rounding of the projections (its
    dependence_tol 1e-6 keeps ε·κ small), the re-diagonalisation rotates by an orthogonal X, and this
    is measured once more: SAFETY · integral_bound(|φ_i|, |φ_j|) for the chain. ΦᵀKΦ: the products
    twice (the block's H and the measurement: 2 gram_bound), ω²·(the M bound), eigh's 10 ε‖H‖ and,
    between an eigenmode and a later vector u, the eigenmode's residual r: uᵀKφ = ω²uᵀMφ + uᵀr with
    |uᵀr| <= ρω²/λ_min(M) for SLEPc's Euclidean relative residual ρ (``residual``, provenance
    max_residual).
    """
    vecs = list(modes.vectors)
    pmax = np.array([node_max(v) for v in vecs])
    Mb = SAFETY * integral_bound(M, mass, 1.0, 1.0, assembly=False) * np.outer(pmax, pmax)
    G = gram_bound(K, vecs, vecs)
    y = K.createVecLeft()
    H = np.empty((len(vecs), len(vecs)))
    for j, v in enumerate(vecs):
        K.mult(v, y)
        H[:, j] = [u.dot(y) for u in vecs]
    w2 = np.abs(np.diag(H))
    eig = np.array([k == "eigen" for k in modes.kinds])
    resid = np.zeros_like(Mb)
    if residual:
        resid[np.ix_(eig, ~eig)] = (residual * w2[eig] / mass_min(M))[:, None]
    Kb = 2 * G + np.maximum.outer(w2, w2) * Mb + np.maximum(resid, resid.T) + 10 * EPS * np.abs(H).max()
    return Mb, Kb
