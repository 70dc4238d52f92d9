"""Frequency-response, static and inertia-relief modes: their defining properties.

Body: the steel bar of tests/reduction/bodies.py (0.6 x 0.04 x 0.06 m, Q2 hexahedra,
6,405 DOFs). References are full solves of the same discrete problems by a separate
code path (reference.algebra.direct.DirectSolver / reference.algebra.constrained.ConstrainedSystem,
one right-hand side at a time).

Tolerance for "reproduces" (:func:`_reproduce_bound`): an frm lies in span Φ, so the
Galerkin solution in span Φ is that frm exactly; what is left is round-off — the frm and
the reference are two solves of (K − ω₀²M)u = p, each within solve_bound(κ) of the exact
u with κ = ω_max²/min_i|ω_i² − ω₀²| (tests/reduction/scales.py), and the reduced solve adds
solve_bound(κ_r) of its (small, dense) matrix, SAFETY for the orthogonalisation before it.
That is 1e-6 to 1e-5 here; a basis that misses the load's response is off by 1e-3 and more.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from petsc4py import PETSc

from core.errors import InputError
from reduction.eigenmodes import eigenmodes, rigid_body_modes
from reduction.frm import frequency_response_modes
from reduction.orthogonalise import orthogonalise
from reduction.quality import completeness_errors, reduced_system
from reduction.static_modes import inertia_relief_modes, static_modes
from reduction.unit_loads import unit_loads
from reference.algebra.constrained import ConstrainedSystem, determinate_support_dofs
from reference.algebra.direct import DirectSolver
from reference.components import LOAD_COMPONENTS
from tests.reduction.bodies import bar
from tests.reduction.scales import LEBESGUE, integral_bound, node_max, omega_max_sq, rigid_gram_bound
from tests.tolerances import BACKWARD, SAFETY, cond, eig_bound, gamma, solve_bound

RHO = 7850.0


def _mass(body) -> float:
    return RHO * body.width * body.height * body.length


def _reproduce_bound(body, ms, lowest, omega_hz=0.0, constraints=()):
    """Round-off bound of completeness_errors for loads whose responses lie in span Φ (module text).

    lowest: min_i |ω_i² − ω₀²| over the eigenvalues of the full problem, (rad/s)².
    """
    Kr, Mr, Cr = reduced_system(ms, body.K, body.M, list(constraints))
    m, k = Kr.shape[0], Cr.shape[0]
    A = np.zeros((m + k, m + k))
    A[:m, :m] = Kr - (2 * math.pi * omega_hz) ** 2 * Mr
    A[:m, m:], A[m:, :m] = Cr.T, Cr
    return 2 * solve_bound(omega_max_sq(body.K, body.M) / lowest) + solve_bound(cond(A), safety=SAFETY)


@pytest.fixture(scope="module")
def body():
    return bar()


@pytest.fixture(scope="module")
def free_em(body):
    return eigenmodes(body.K, body.M, 6, free=True, coords=body.coords, rigid=True)


def _full_solutions(A, vecs):
    """Independent reference: one DirectSolver, one solve per load."""
    solver = DirectSolver(A, prefix="test_full_")
    try:
        return [solver.solve(v) for v in vecs]
    finally:
        solver.destroy()


def _shifted(K, M, f_hz):
    A = K.duplicate(copy=True)
    A.axpy(-(2 * math.pi * f_hz) ** 2, M)
    A.setOption(A.Option.SYMMETRIC, True)
    return A


@pytest.mark.roundoff
def test_em_plus_frm_reproduce_the_frequency_response_at_omega0(body, free_em):
    loads = unit_loads(body.interfaces, LOAD_COMPONENTS)          # forces and moments at both ends: 12
    fr = frequency_response_modes(body.K, body.M, loads, free=True, first_hz=free_em.frequencies_hz[6])
    f0 = fr.provenance["frm"]["omega0_hz"]
    assert f0 == pytest.approx(free_em.frequencies_hz[6] / 2, rel=gamma(4), abs=0)   # a halving, a few roundings
    assert fr.provenance["frm"]["factorisations"] == 1
    # Sylvester's law of inertia: K − ω₀²M has as many negative pivots as eigenvalues below ω₀²:
    # the six rigid modes (ω₀ = ω₁/2 lies below every elastic one).
    assert fr.provenance["frm"]["negative_pivots"] == 6
    ms, dropped = orthogonalise(free_em.concat(fr), body.K, body.M)
    assert not dropped and len(ms) == 6 + 6 + 12
    full = _full_solutions(_shifted(body.K, body.M, f0), [v for _, v in loads])
    errs = completeness_errors(ms, body.K, body.M, loads, omega_hz=f0, full=full)
    # Free body at ω₀ = ω₁/2: the rigid modes lie ω₀² below the shift, the elastic ones 3ω₀² above it.
    tol = _reproduce_bound(body, ms, (2 * math.pi * f0) ** 2, omega_hz=f0)
    print("frm completeness at ω₀:", errs, "bound", tol)
    assert errs.max() < tol, (errs, tol)
    # At another frequency the same basis is no longer exact: the test can fail.
    far = completeness_errors(ms, body.K, body.M, loads, omega_hz=3 * f0)
    assert far.max() > 100 * tol, (far, tol)


@pytest.mark.roundoff
def test_block_solve_methods_agree(body, free_em):
    loads = unit_loads(body.interfaces)
    a = frequency_response_modes(body.K, body.M, loads, free=True, omega0=100.0, method="matsolve")
    b = frequency_response_modes(body.K, body.M, loads, free=True, omega0=100.0, method="loop")
    # Two block-solve methods on one factorisation: each within solve_bound(κ) of the exact solution,
    # κ = ω_max²/ω₀² (ω₀ = 2π·100 Hz lies ω₀² above the rigid modes and below ω₁); a column solved for
    # the wrong load differs by O(1).
    kappa = omega_max_sq(body.K, body.M) / min((2 * math.pi * 100.0) ** 2,
                                               (2 * math.pi * free_em.frequencies_hz[6]) ** 2 - (2 * math.pi * 100.0) ** 2)
    for x, y in zip(a.vectors, b.vectors):
        d = x.copy()
        d.axpy(-1.0, y)
        assert d.norm() / y.norm() < 2 * solve_bound(kappa)
    assert a.provenance["frm"]["omega0_hz"] == 100.0 and a.provenance["frm"]["rule"] == "given"


@pytest.mark.roundoff
def test_half_first_computes_the_first_frequency_when_not_given(body, free_em):
    fr = frequency_response_modes(body.K, body.M, unit_loads(body.interfaces)[:1], free=True, coords=body.coords)
    p = fr.provenance["frm"]
    assert p["eigen_solves"] == 1
    # Two eigen solves (1 and 6 pairs) of the same pencil: each within eig_bound(ω_max², ω₁²) (their
    # tolerance enters squared), a frequency half of it.
    w1sq = (2 * math.pi * free_em.frequencies_hz[6]) ** 2
    assert p["first_hz"] == pytest.approx(free_em.frequencies_hz[6], rel=eig_bound(omega_max_sq(body.K, body.M), w1sq),
                                          abs=0)


@pytest.mark.roundoff
def test_static_modes_reproduce_the_supported_static_response(body):
    C = body.interfaces["end0"].columns                          # end0 held: Bᵀu = 0 (all six)
    loads = unit_loads({"end1": body.interfaces["end1"]}, LOAD_COMPONENTS)
    st = static_modes(body.K, loads, constraints=C)
    assert st.provenance["static"]["factorisations"] == 1
    em = eigenmodes(body.K, body.M, 4, free=False, constraints=C)
    ms, dropped = orthogonalise(em.concat(st), body.K, body.M)
    assert not dropped
    system = ConstrainedSystem(body.K, C, prefix="test_static_")
    full = [system.solve(v)[0] for _, v in loads]
    system.destroy()
    errs = completeness_errors(ms, body.K, body.M, loads, constraints=C, full=full)
    tol = _reproduce_bound(body, ms, (2 * math.pi * em.frequencies_hz[0]) ** 2, constraints=C)   # static: ω₁² lowest
    print("static completeness:", errs, "bound", tol)
    assert errs.max() < tol, (errs, tol)
    # Eigenmodes alone are not complete for these loads (the test is discriminating).
    assert completeness_errors(em, body.K, body.M, loads, constraints=C, full=full).max() > max(1e-3, 100 * tol)


@pytest.mark.roundoff
def test_frm_of_a_supported_body_at_omega0(body):
    C = body.interfaces["end0"].columns
    loads = unit_loads({"end1": body.interfaces["end1"]})
    em = eigenmodes(body.K, body.M, 3, free=False, constraints=C)
    fr = frequency_response_modes(body.K, body.M, loads, free=False, constraints=C,
                                  first_hz=em.frequencies_hz[0])
    f0 = fr.provenance["frm"]["omega0_hz"]
    ms, _ = orthogonalise(em.concat(fr), body.K, body.M)
    system = ConstrainedSystem(_shifted(body.K, body.M, f0), C, prefix="test_sfrm_")
    full = [system.solve(v)[0] for _, v in loads]
    system.destroy()
    errs = completeness_errors(ms, body.K, body.M, loads, omega_hz=f0, constraints=C, full=full)
    w0sq, w1sq = (2 * math.pi * f0) ** 2, (2 * math.pi * em.frequencies_hz[0]) ** 2
    tol = _reproduce_bound(body, ms, w1sq - w0sq, omega_hz=f0, constraints=C)      # ω₀ = ω₁/2, below all
    assert errs.max() < tol, (errs, tol)
    # The supports hold exactly: the Schur step leaves c_iᵀu at the rounding of its dot products and update,
    # γ_N |c_i|ᵀ(|y| + |Z||λ|) with y ≈ u (the penalty γCCᵀ already nearly holds the support) — no κ;
    # SAFETY for that estimate. A penalty alone would leave ~1e-6 of ‖c‖‖u‖.
    n = body.K.getSize()[0]
    cn = np.array([c.norm() for c in C])
    for v in fr.vectors:
        got = np.abs(body.interfaces["end0"].motion(v))
        assert np.all(got <= SAFETY * gamma(n + 7) * cn * v.norm()), got / (gamma(n + 7) * cn * v.norm())


@pytest.mark.roundoff
def test_inertia_relief_modes(body):
    rig = rigid_body_modes(body.M, body.coords, K=body.K)
    loads = unit_loads(body.interfaces, LOAD_COMPONENTS)
    ir = inertia_relief_modes(body.K, body.M, loads, rigid=rig)
    assert ir.provenance["inertia_relief"]["factorisations"] == 1
    mv = body.M.createVecLeft()
    r = body.K.createVecLeft()
    # Round-off scales: rig's rounding E = |RᵀMR − I| (scales.rigid_gram_bound), the modes' sizes, and the
    # 3-2-1 support the solve holds (its 6×6 block R_s of the rigid modes: reactions = R_s⁻ᵀ(Rᵀ f)).
    mass, n = _mass(body), body.K.getSize()[0]
    E = rigid_gram_bound(body.M, body.coords, rig, mass)
    rmax = np.array([node_max(rv) for rv in rig.vectors])
    dofs = determinate_support_dofs(list(rig.vectors))
    Rs = np.array([[rv.getValue(d) for d in dofs] for rv in rig.vectors])
    k_inf = body.K.norm(PETSc.NormType.INFINITY)
    for (name, p), u in zip(loads, ir.vectors):
        body.M.mult(u, mv)
        # Rᵀ M u = 0: u is the solve's result with R projected out once (u − R RᵀMu): 3 integral_bound
        # (coefficient, update, this measurement) — ~1e-11 of ‖u‖_M·‖r‖_M, the solve alone leaves ~1e-7.
        bound = 3 * np.array([integral_bound(body.M, mass, rm, node_max(u), assembly=False) for rm in rmax])
        assert np.all(np.abs(rig.dot(mv)) <= bound), (name, np.abs(rig.dot(mv)) / bound)
        # K u = (I − M R Rᵀ) p: the relieved load, self-equilibrated.
        body.K.mult(u, r)
        f = p.copy()
        for rv in rig.vectors:
            body.M.mult(rv, mv)
            f.axpy(-rv.dot(p), mv)
        # Rᵀf = (I − RᵀMR) Rᵀp exactly, rounded: E·|Rᵀp| plus γ_n of the products' terms
        # (|r_k|ᵀ|p| twice, Σ_l |r_l·p| |r_k|ᵀ|M||r_l| <= Σ_l |r_l·p| Λ²m max|r_k| max|r_l|).
        rp = np.abs(rig.dot(p))
        balance = E @ rp + gamma(n + 400) * rmax * (2 * p.norm(1) + LEBESGUE ** 2 * mass * (rp @ rmax))
        assert np.all(np.abs(rig.dot(f)) <= balance), (name, np.abs(rig.dot(f)) / balance)
        # K u − f: a backward-stable solve's residual, BACKWARD ‖K‖ ‖u₀‖ (no κ: a residual), for the solved
        # u₀ = u + R c (its rigid part, at most ‖u‖ again on this bar: SAFETY); the support's reactions,
        # <= ‖R_s⁻ᵀ‖ |Rᵀf|; K R c and this product, γ_k ‖K‖ ‖u‖ each. ~1e-7 of ‖f‖ (‖K‖‖u‖ ≈ 1e5 ‖f‖
        # for this smooth u), where a load not self-equilibrated leaves its reactions, O(‖f‖).
        r.axpy(-1.0, f)
        bound = (SAFETY * BACKWARD * k_inf * u.norm() + np.linalg.norm(np.linalg.inv(Rs.T), 2) * np.linalg.norm(balance))
        assert r.norm() < bound, (name, r.norm() / bound, r.norm() / f.norm())
    # K u = p_IR together with Rᵀ M u = 0 determine u uniquely (K is nonsingular on the
    # M-orthogonal complement of its null space R), so these two checks are the whole definition.
    # (The low-frequency limit of the frm with the rigid part removed, Richardson-extrapolated,
    # agrees to 4e-4 at ω = ω₁/10 — the O(ω⁴) truncation — but loses digits to cancellation below.)


def test_bad_input(body):
    loads = unit_loads(body.interfaces)
    with pytest.raises(InputError, match="omega0"):
        frequency_response_modes(body.K, body.M, loads, free=True, omega0=-5.0)
    with pytest.raises(InputError, match="coords"):
        frequency_response_modes(body.K, body.M, loads, free=True)
    with pytest.raises(InputError, match="pairs"):
        frequency_response_modes(body.K, body.M, [body.interfaces["end0"].columns[0]], free=True, omega0=10.0)
    with pytest.raises(InputError, match="Fq"):
        unit_loads(body.interfaces, ("Fx", "Fq"))
    with pytest.raises(InputError, match="not among"):
        unit_loads(body.interfaces, {"p7": ("Fx",)})
