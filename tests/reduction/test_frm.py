"""Frequency-response, static and inertia-relief modes: their defining properties.

Body: the steel bar of tests/reduction/bodies.py (0.6 x 0.04 x 0.06 m, Q2 hexahedra,
6,405 DOFs). References are full solves of the same discrete problems by a separate
code path (reference.linear_solver.DirectSolver / reference.constraints.ConstrainedSystem,
one right-hand side at a time).

Tolerance 1e-8 (relative) for "reproduces": an frm lies in span Φ, so the Galerkin
solution in span Φ is that frm exactly; what is left is round-off of the factorised
solves (measured ~2e-11 on this bar) amplified by the reduced system's condition.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from meshes.errors import InputError
from reduction.eigenmodes import eigenmodes, rigid_body_modes
from reduction.frm import frequency_response_modes
from reduction.orthogonalise import orthogonalise
from reduction.quality import completeness_errors, reduced_response
from reduction.static_modes import inertia_relief_modes, static_modes
from reduction.unit_loads import unit_loads
from reference.constraints import ConstrainedSystem
from reference.interfaces import LOAD_COMPONENTS
from reference.linear_solver import DirectSolver
from tests.reduction.bodies import bar

REPRODUCE_TOL = 1e-8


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


def test_em_plus_frm_reproduce_the_frequency_response_at_omega0(body, free_em):
    loads = unit_loads(body.interfaces, LOAD_COMPONENTS)          # forces and moments at both ends: 12
    fr = frequency_response_modes(body.K, body.M, loads, free=True, first_hz=free_em.frequencies_hz[6])
    f0 = fr.provenance["frm"]["omega0_hz"]
    assert f0 == pytest.approx(free_em.frequencies_hz[6] / 2, rel=1e-15)
    assert fr.provenance["frm"]["factorisations"] == 1
    # Sylvester's law of inertia: K − ω₀²M has as many negative pivots as eigenvalues below ω₀²:
    # the six rigid modes (ω₀ = ω₁/2 lies below every elastic one).
    assert fr.provenance["frm"]["negative_pivots"] == 6
    ms, dropped = orthogonalise(free_em.concat(fr), body.K, body.M)
    assert not dropped and len(ms) == 6 + 6 + 12
    full = _full_solutions(_shifted(body.K, body.M, f0), [v for _, v in loads])
    errs = completeness_errors(ms, body.K, body.M, loads, omega_hz=f0, full=full)
    print("frm completeness at ω₀:", errs)
    assert errs.max() < REPRODUCE_TOL, errs
    # At another frequency the same basis is no longer exact: the test can fail.
    far = completeness_errors(ms, body.K, body.M, loads, omega_hz=3 * f0)
    assert far.max() > 1e3 * REPRODUCE_TOL, far


def test_block_solve_methods_agree(body, free_em):
    loads = unit_loads(body.interfaces)
    a = frequency_response_modes(body.K, body.M, loads, free=True, omega0=100.0, method="matsolve")
    b = frequency_response_modes(body.K, body.M, loads, free=True, omega0=100.0, method="loop")
    for x, y in zip(a.vectors, b.vectors):
        d = x.copy()
        d.axpy(-1.0, y)
        assert d.norm() / y.norm() < 1e-9
    assert a.provenance["frm"]["omega0_hz"] == 100.0 and a.provenance["frm"]["rule"] == "given"


def test_half_first_computes_the_first_frequency_when_not_given(body, free_em):
    fr = frequency_response_modes(body.K, body.M, unit_loads(body.interfaces)[:1], free=True, coords=body.coords)
    p = fr.provenance["frm"]
    assert p["eigen_solves"] == 1
    assert p["first_hz"] == pytest.approx(free_em.frequencies_hz[6], rel=1e-9)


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
    print("static completeness:", errs)
    assert errs.max() < REPRODUCE_TOL, errs
    # Eigenmodes alone are not complete for these loads (the test is discriminating).
    assert completeness_errors(em, body.K, body.M, loads, constraints=C, full=full).max() > 1e-3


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
    assert errs.max() < REPRODUCE_TOL, errs
    for v in fr.vectors:                                          # the supports hold exactly
        assert np.abs(body.interfaces["end0"].motion(v)).max() < 1e-12 * v.norm()


def test_inertia_relief_modes(body):
    rig = rigid_body_modes(body.M, body.coords, K=body.K)
    loads = unit_loads(body.interfaces, LOAD_COMPONENTS)
    ir = inertia_relief_modes(body.K, body.M, loads, rigid=rig)
    assert ir.provenance["inertia_relief"]["factorisations"] == 1
    mv = body.M.createVecLeft()
    r = body.K.createVecLeft()
    for (name, p), u in zip(loads, ir.vectors):
        body.M.mult(u, mv)
        assert np.abs(rig.dot(mv)).max() < 1e-12 * math.sqrt(u.dot(mv)), name   # Rᵀ M u = 0
        # K u = (I − M R Rᵀ) p: the relieved load, self-equilibrated.
        body.K.mult(u, r)
        f = p.copy()
        for rv in rig.vectors:
            body.M.mult(rv, mv)
            f.axpy(-rv.dot(p), mv)
        assert np.abs(rig.dot(f)).max() < 1e-12 * p.norm(1)
        r.axpy(-1.0, f)
        assert r.norm() < 1e-9 * f.norm(), name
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
