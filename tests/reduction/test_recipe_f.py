"""Model F (the paper's recipe) on the anti-roll bar, load case 3, and the recipe's report.

Anti-roll bar: examples/reference/antiroll_bar_lc3.toml on a coarse mesh (size 19 mm,
swept 10-node tetrahedra, 14,475 DOFs), supported by interface constraints x at p1,
xyz at p7, xz at p14, force (0, 0, −1000) N at p20. The reference is the nodal linear
static solution (model A) on the same mesh.

The modes are those of the *free* bar (Buckens frame, as the paper computes them); the
supports are imposed on the reduced system: the six rigid modes are part of the basis
(the reference-frame coordinates) and the six constraint rows Bᵀφ of the supported
components enter the reduced static system with Lagrange multipliers (the paper's
n_q + 12 unknowns; reduction.quality.reduced_response). Mode counts below are elastic
modes, rigid ones not counted.
"""
from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from reduction.eigenmodes import eigenmodes
from reduction.frm import frequency_response_modes
from reduction.quality import reduced_response
from reduction.recipe_f import recipe_f
from reduction.selection import interface_points, participation_factors, select_by_participation
from reduction.unit_loads import unit_loads
from reference.analyses import linear_static
from reference.case import load_case
from reference.model import build_model
from tests.conftest import ROOT
from tests.reduction.bodies import bar
from tests.tolerances import SAFETY, gamma

F_A_HZ = 100.0        # upper frequency of interest: eigenmodes to 200 Hz, frm kept to 600 Hz


@pytest.fixture(scope="module")
def lc3():
    case = load_case(f"{ROOT}/examples/reference/antiroll_bar_lc3.toml",
                     {"mesh.size": 0.019, "analysis.type": "linear_static"})
    model = build_model(case, MPI.COMM_WORLD)
    assert not model.dirichlet and len(model.constraint_vecs) == 6   # K, M are the free bar's
    u, _ = linear_static.solve(model)
    return model, model.interfaces["p20"].motion(u)


def _p20_errors(model, modes, ref):
    _, u, _ = reduced_response(modes, model.K, model.M, model.load_vector(), constraints=model.constraint_vecs)
    got = model.interfaces["p20"].motion(u)
    comp = got / ref - 1.0
    e_u = np.linalg.norm(got[:3] - ref[:3]) / np.linalg.norm(ref[:3])
    e_r = np.linalg.norm(got[3:] - ref[3:]) / np.linalg.norm(ref[3:])
    return comp, e_u, e_r


def _row(label, n, comp, e_u, e_r):
    cells = " ".join(f"{100 * c:8.2f}" for c in comp)
    print(f"{label:>14} {n:3d}  {cells}   |Δu|/|u| {100 * e_u:6.2f} %  |Δφ|/|φ| {100 * e_r:6.2f} %")


def test_model_f_reproduces_the_nodal_static_solution_at_point_20(lc3):
    model, ref = lc3
    K, M = model.K, model.M
    coords = model.eb.owned_node_coordinates()
    loads = unit_loads(model.interfaces)                          # forces at p1, p7, p14, p20: 12
    res = recipe_f(K, M, loads, F_A_HZ, coords=coords, progress=print)
    steps = {s.name: s.detail for s in res.steps}
    assert steps["frequency-response modes"]["count"] == 12
    assert steps["frequency-response modes"]["factorisations"] == 1
    ms = res.modes
    n_elastic = sum(k != "rigid" for k in ms.kinds)
    comp_f, eu_f, er_f = _p20_errors(model, ms, ref)

    # The rows of the paper's Table 3 (load case 3), printed beside: truncated eigenmode sets and a
    # participation-factor set of 15 from 30 free-free eigenmodes, same reduced solve.
    em = eigenmodes(K, M, 30, free=True, coords=coords, rigid=True)
    u_static, _ = linear_static.solve(model)
    factors = participation_factors(em, M, [u_static], interface_points(model.interfaces["p20"]))
    pf15, _ = select_by_participation(em, factors, count=15)
    print("\nanti-roll bar LC3, point 20, error in % vs nodal linear static "
          "(ux uy uz φx φy φz):", np.round(ref, 5))
    for label, modes in (("first 10 em", em.subset(range(16))), ("first 15 em", em.subset(range(21))),
                         ("15 em-pf", pf15)):
        _row(label, sum(k != "rigid" for k in modes.kinds), *_p20_errors(model, modes, ref))
    _row("model F", n_elastic, comp_f, eu_f, er_f)
    print("pf-selected eigenmodes:", [g for g in pf15.generators if g.startswith("eigen")])

    assert n_elastic <= 20
    # Modelling tolerance, not round-off: model F's truncation error at point 20 (its 11 elastic modes),
    # deterministic — the same on every processor. 2 % is an accuracy target for the recipe; a mode
    # set's truncation error has no closed form on this geometry, so it is not derived here.
    assert eu_f < 0.02 and er_f < 0.02, (eu_f, er_f)


@pytest.mark.roundoff
def test_recipe_reports_every_choice():
    b = bar()
    loads = unit_loads(b.interfaces)
    f_a = 600.0                                # eigenmodes to 1.2 kHz, frm to 3.6 kHz
    res = recipe_f(b.K, b.M, loads, f_a, coords=b.coords, min_contribution=0.03)
    steps = {s.name: s.detail for s in res.steps}
    assert list(steps) == ["unit loads", "eigenmodes", "frequency-response modes", "orthogonalise",
                           "deselect by frequency", "deselect by modal contribution", "result"]
    e = steps["eigenmodes"]
    assert all(f <= 2 * f_a for f in e["frequencies_hz"]) and e["selected"] >= 1 and e["rigid"] == 6
    assert steps["frequency-response modes"]["omega0_hz"] == pytest.approx(e["first_hz"] / 2, rel=gamma(4), abs=0)
    fr = res.modes.of_kind("frm").frequencies_hz
    assert np.all(fr <= 6 * f_a)
    dropped = [d for d in res.dropped if "above" in d.reason]
    assert len(dropped) == steps["deselect by frequency"]["dropped"] and all(d.value > 6 * f_a for d in dropped)
    r = steps["result"]
    assert r["modes"] == len(res.modes) == r["rigid"] + r["eigen"] + r.get("frm", 0)
    print(res.report())
    no_rigid = recipe_f(b.K, b.M, loads, f_a, coords=b.coords, rigid=False)
    assert "rigid" not in no_rigid.modes.kinds
    assert len(no_rigid.modes) == len(res.modes) - 6 + steps["deselect by modal contribution"]["dropped"]


@pytest.mark.roundoff
def test_recipe_on_a_supported_body_keeps_the_supports():
    b = bar()
    C = b.interfaces["end0"].columns
    loads = unit_loads({"end1": b.interfaces["end1"]})
    res = recipe_f(b.K, b.M, loads, 300.0, free=False, constraints=C)
    assert "rigid" not in res.modes.kinds and "frm" in res.modes.kinds
    # Round-off: each constrained solve's Schur step leaves c_iᵀu at the rounding of its own products,
    # γ_N|c_i|ᵀ(|y| + |Z||λ|) with y ≈ u: SAFETY·γ_N‖c_i‖‖u‖ (no κ). Gram–Schmidt divides a vector's
    # remainder by its share ρ outside the vectors before it and re-diagonalisation mixes <= m of them:
    # √m/ρ_min more. ρ of the frm (down to 3e-3: a tip force is mostly the first mode) is recomputed
    # from the recipe's own eigenmodes and ω₀. ~1e-8 of ‖c‖‖v‖, where a penalty leaves ~1e-6.
    steps = {s.name: s.detail for s in res.steps}
    em = eigenmodes(b.K, b.M, steps["eigenmodes"]["selected"], free=False, constraints=C)
    fr = frequency_response_modes(b.K, b.M, loads, free=False, constraints=C,
                                  omega0=steps["frequency-response modes"]["omega0_hz"])
    mv = b.M.createVecLeft()
    rho = []
    for u in fr.vectors:
        b.M.mult(u, mv)
        c = em.dot(mv) / np.sqrt(u.dot(mv))
        rho.append(np.sqrt(max(1.0 - c @ c, 0.0)))
    n, m = b.K.getSize()[0], len(res.modes)
    cn = np.array([c.norm() for c in C])
    for v in res.modes.vectors:
        bound = SAFETY * gamma(n + 7) * cn * v.norm() * np.sqrt(m) / min(rho)
        got = np.abs(b.interfaces["end0"].motion(v))
        assert np.all(got <= bound), (got / bound).max()
