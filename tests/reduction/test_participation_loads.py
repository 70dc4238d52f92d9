"""Model E from interface loads: `[modes] select = {count = N, loads = [...] | "LOADS.toml", points = [...]}`.

The body is the small steel bar of tests/bar_inputs.py (0.4 x 0.08 x 0.05 m, 4455 DOFs). Two checks:

* the same loads given both ways select the same modes: the bar in the clamped frame (root held,
  Bᵀφ = 0 there) with a tip load of all six components, once as a case file (root supported, the
  load at the tip) and once as an interface load set. Both routes solve K u = f with the root's six
  rows held, so their factors agree to the solve's round-off;
* the free-free bar (Buckens frame) against the closed form: its load state is the inertia-relief
  deformation, whose modal coordinates are q_k = φ_kᵀ f / ω_k² (φ_kᵀ M R = 0), f = Σ L_c b_c; the
  shares |b_cᵀφ_k q_k| / Σ_j |b_cᵀφ_j q_j| are computed from the eigenmodes alone, no static solve.
"""
from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from reduction.body_file import load_body_file
from reduction.eigenmodes import eigenmodes
from reduction.reduce_body import reduce_body
from reduction.selection import frame_deformations, interface_load_vector
from tests.bar_inputs import BAR, BAR_MESH
from tests.reference.conditioning import bar_kappa
from tests.tolerances import SAFETY, solve_bound

TIP = [30.0, 100.0, -20.0, 5.0, 2.0, 1.0]            # N, N·m: every component, so every mode family moves
ROOT = [-10.0, 40.0, 15.0, -3.0, 1.0, 0.5]

CASE = BAR_MESH + f"""
[[supports]]
interface = "root"
[[loads]]
interface = "tip"
force = {TIP[:3]}
moment = {TIP[3:]}
[analysis]
type = "linear_static"
"""

CLAMPED = '[frame]\ntype = "clamped"\ninterface = "root"\n'


def _body(tmp_path, select: str, eigen: int = 10, frame: str = "", name: str = "body.toml"):
    path = tmp_path / name
    path.write_text('title = "selection bar"\n' + BAR_MESH + frame + f"[modes]\neigen = {eigen}\nselect = {select}\n")
    return str(path)


def _kappa():
    return bar_kappa(E=210e9, nu=0.3, **BAR)


def test_loads_and_a_case_file_select_the_same_modes(tmp_path):
    (tmp_path / "tipload.toml").write_text(CASE)
    by_case = _body(tmp_path, '{count = 4, cases = ["tipload.toml"], points = ["tip"]}', frame=CLAMPED,
                    name="case.toml")
    (tmp_path / "tip.loads.toml").write_text(f'[[load_sets]]\nname = "tip load"\ninterfaces = {{tip = {TIP}}}\n')
    by_file = _body(tmp_path, '{count = 4, loads = "tip.loads.toml", points = ["tip"]}', frame=CLAMPED,
                    name="file.toml")
    a = reduce_body(load_body_file(by_case), MPI.COMM_WORLD).modes.provenance["selection"]
    b = reduce_body(load_body_file(by_file), MPI.COMM_WORLD).modes.provenance["selection"]
    assert b["loads"] == ["tip load"] and b["loads_file"] == "tip.loads.toml" and a["cases"] == ["tipload.toml"]
    assert a["kept"] == b["kept"] and len(a["kept"]) == 4
    # The two routes solve the same held system (K, the root's six rows) for the same f: their factors differ
    # by the solves' round-off, solve_bound(κ) relative to the deformation, on shares of at most 1.
    bound = SAFETY * solve_bound(_kappa())
    assert set(a["factors"]) == set(b["factors"])
    for g, fa in a["factors"].items():
        assert abs(fa - b["factors"][g]) <= bound, (g, fa, b["factors"][g], bound)
    # the ranking is not a tie: the 4th and 5th largest factors are apart by far more than the bound
    ranked = sorted(a["factors"].values(), reverse=True)
    assert ranked[3] - ranked[4] > 100 * bound, ranked


def test_free_free_factors_are_the_closed_form_ones(tmp_path):
    loads = [{"tip": TIP}, {"root": ROOT, "tip": [0.0, 0.0, 50.0]}]
    inline = "[" + ", ".join("{interfaces = {" + ", ".join(f"{k} = {v}" for k, v in ls.items()) + "}}"
                             for ls in loads) + "]"
    n = 8
    r = reduce_body(load_body_file(_body(tmp_path, f'{{count = 3, loads = {inline}, points = ["tip", "root"]}}',
                                         eigen=n)), MPI.COMM_WORLD)
    sel = r.modes.provenance["selection"]
    model = r.model
    K, M = model.K, model.M
    cand = eigenmodes(K, M, n, free=True, coords=model.eb.owned_node_coordinates(), frame="buckens", rigid=True)
    eig = [i for i, k in enumerate(cand.kinds) if k == "eigen"]
    phis = [cand.vectors[i] for i in eig]
    om2 = (2 * np.pi * np.asarray(cand.frequencies_hz)[eig]) ** 2
    ifaces = [model.interfaces["tip"], model.interfaces["root"]]
    b = np.array([np.concatenate([i.motion(p) for i in ifaces]) for p in phis])        # (m, 12): b_cᵀ φ_k
    Kphi, Mphi = K.createVecLeft(), M.createVecLeft()
    expected = np.zeros(len(phis))
    tol = np.zeros(len(phis))
    for ls in loads:
        f = interface_load_vector(model.interfaces, ls)
        q = np.array([p.dot(f) for p in phis]) / om2                                    # closed form
        # The identity q_k = φ_kᵀ f / ω_k² holds for exact eigenpairs: with the residual ρ_k = Kφ_k − ω_k² Mφ_k
        # the inertia-relief solution's coordinate is (φ_kᵀ f − ρ_kᵀ u) / ω_k², so |Δq_k| ≤ ‖ρ_k‖ ‖u‖ / ω_k²,
        # plus the solve's own error (solve_bound(κ) of ‖u‖ in the M-norm, φ_k M-normal).
        u = frame_deformations(K, M, [f], free=True, coords=model.eb.owned_node_coordinates())[0]
        Mu = M.createVecLeft()
        M.mult(u, Mu)
        u_m = np.sqrt(u.dot(Mu))
        dq = np.empty(len(phis))
        for k, p in enumerate(phis):
            K.mult(p, Kphi)
            M.mult(p, Mphi)
            Kphi.axpy(-om2[k], Mphi)
            dq[k] = Kphi.norm() * u.norm() / om2[k] + solve_bound(_kappa()) * u_m
        d = np.abs(b * q[:, None])                                                     # (m, C)
        dd = np.abs(b) * dq[:, None]                                                    # bound on |Δd|
        total = d.sum(axis=0)
        share = d / total
        # |Δ share| ≤ (|Δd_k| + share_k Σ_j |Δd_j|) / (Σ_j d_j − Σ_j |Δd_j|)
        err = (dd + share * dd.sum(axis=0)) / (total - dd.sum(axis=0))
        for k in range(len(phis)):
            c = int(np.argmax(share[k]))
            if share[k, c] > expected[k]:
                expected[k], tol[k] = share[k, c], err[k].max()
    got = np.array([sel["factors"][cand.generators[i]] for i in eig])
    assert np.all(np.abs(got - expected) <= SAFETY * tol), (got, expected, tol)
    top = sorted(range(len(phis)), key=lambda k: -expected[k])[:3]
    assert sel["kept"] == [cand.generators[eig[k]] for k in sorted(top)]
    assert sel["loads"] == ["load set 1", "load set 2"] and "loads_file" not in sel


@pytest.mark.parametrize("select, message", [
    ('{count = 3, cases = ["x.toml"], loads = [{interfaces = {tip = [1.0, 0.0, 0.0]}}], points = ["tip"]}',
     "either cases"),
    ('{count = 3, loads = [{interfaces = {p20 = [1.0, 0.0, 0.0]}}], points = ["tip"]}', "names 'p20'"),
    ('{count = 3, loads = [{interfaces = {tip = [1.0, 0.0]}}], points = ["tip"]}', "give \\[Fx, Fy, Fz, Mx"),
    ('{count = 3, loads = [{interfaces = {tip = [0.0, 0.0, 0.0]}}], points = ["tip"]}', "every load is zero"),
    ('{count = 3, loads = [], points = ["tip"]}', "give load sets"),
    ('{count = 3, loads = "nowhere.toml", points = ["tip"]}', "nowhere.toml' does not exist"),
    ('{count = 3, loads = "measured", points = ["tip"]}', "a study measures in its reference run"),
    ('{count = 3, loads = [{interfaces = {tip = [1.0, 0.0, 0.0]}, frame = "body"}], points = ["tip"]}',
     "unknown key 'frame'"),
])
def test_bad_load_sets_are_named_before_any_work(tmp_path, select, message):
    with pytest.raises(InputError, match=message):
        load_body_file(_body(tmp_path, select))
