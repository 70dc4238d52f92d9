"""Model C for the reduced body: reduced SVK internal force (K1, K2, K3) and static modal derivatives.

Bodies: the steel bar of tests/reduction/bodies.py (0.6 × 0.04 × 0.06 m, Q2 hexahedra,
6,405 DOFs) and the same section 1.0 m long (10,605 DOFs).

References:
* the full SVK operator (reference.hyperelastic.SVKOperator: UFL forms, assembled) for
  f_r(q) = Φᵀ f_int(Φq), the tangent and the energy. Both sides are the same quadrature of the
  same cubic polynomial summed in another order, so they agree to round-off: tolerance 1e-10
  relative (measured ~1e-15);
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

from meshes.errors import InputError
from reduction.body_file import parse_body_file
from reduction.augment import augment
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

IDENTITY_TOL = 1e-10
E, WIDTH, HEIGHT = 210e9, 0.04, 0.06
comm = MPI.COMM_WORLD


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


def test_reduced_force_tangent_energy_are_the_projected_full_svk(body, basis, reduced):
    op = SVKOperator(body.eb)
    rng = np.random.default_rng(7)
    shape_max = max(v.norm(PETSc.NormType.NORM_INFINITY) for v in basis.vectors)
    assert _rel(reduced.k1, basis.project(body.K)) < IDENTITY_TOL   # straight cells: both rules exact for K
    for u_over_l in (0.01, 0.1, 0.5):
        q = rng.standard_normal(len(basis))
        q *= u_over_l * body.length / (np.abs(q).sum() * shape_max)      # max |Φq| <= u_over_l · L
        u = basis.combine(q)
        full = basis.dot(op.internal_force(u))
        f = reduced.internal_force(q)
        shares = (np.abs(reduced.quadratic(q)).max() / np.abs(full).max(),
                  np.abs(reduced.cubic(q)).max() / np.abs(full).max())
        err_f = _rel(f, full)
        err_t = _rel(reduced.tangent(q), basis.project(op.tangent(u)))
        err_w = abs(reduced.energy(q) - op.energy(u)) / op.energy(u)
        print(f"|u|/L <= {u_over_l}: K2, K3 shares {shares[0]:.2e}, {shares[1]:.2e}; errors force {err_f:.1e}, "
              f"tangent {err_t:.1e}, energy {err_w:.1e}")
        assert max(err_f, err_t, err_w) < IDENTITY_TOL
    assert min(shares) > 1e-2, shares       # at |u| = L/2 both nonlinear terms matter: not vacuous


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
    assert np.abs(reduced.k2 - A).max() < IDENTITY_TOL * scale
    assert np.abs(A - A.transpose(1, 0, 2)).max() < IDENTITY_TOL * scale   # f_int = ∂W/∂u
    rng = np.random.default_rng(3)
    for _ in range(5):                       # q · K3(q, q, q) = ½ ∫ HᵀH : C : HᵀH >= 0
        q = rng.standard_normal(m)
        assert q @ reduced.cubic(q) > 0.0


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
    err = _rel(B(a, b).getArray(), polarised)
    print("B(a, b) vs polarised SVK force:", err)
    assert err < IDENTITY_TOL


def _cantilever(length):
    """Static tip modes of the bar held at end0 (rigid fit Bᵀu = 0): unit tip deflection (x) and stretch (z)."""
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
    shortening = tip.motion(md.vectors[0])[2]
    return red, shortening


def test_cantilever_axial_coupling_and_shortening_vs_beam_theory():
    errs, ratios = [], []
    for length in (0.6, 1.0):
        red, shortening = _cantilever(length)
        k2_beam = 3.0 * E * WIDTH * HEIGHT / (5.0 * length ** 2)
        err = red.k2[1, 0, 0] / k2_beam - 1.0
        err_md = shortening / (-6.0 / (5.0 * length)) - 1.0
        print(f"L = {length}: K2[a,t,t] = {red.k2[1, 0, 0]:.6e} (beam {k2_beam:.6e}, {err:+.2e}); "
              f"θ_tt tip uz = {shortening:.6f} (beam {-6 / (5 * length):.6f}, {err_md:+.2e}); (w/L)² = "
              f"{(WIDTH / length) ** 2:.1e}")
        assert abs(err) < (WIDTH / length) ** 2
        # Kψ_a = p_a/δ with δ = 1/K1[a,a]: θ's tip stretch is −2 K2[a,t,t]/K1[a,a] exactly (two code paths).
        assert shortening == pytest.approx(-2.0 * red.k2[1, 0, 0] / red.k1[1, 1], rel=1e-9)
        assert red.k2[0, 0, 0] == pytest.approx(0.0, abs=1e-6 * red.k2[1, 0, 0])   # no w² in the bending force
        errs.append(abs(err))
        ratios.append(WIDTH / length)
    rate = math.log(errs[0] / errs[1]) / math.log(ratios[0] / ratios[1])
    print(f"rate of the beam-theory difference in w/L: {rate:.3f}")
    assert 1.8 < rate < 2.2, rate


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

    dKs = [dK(j) for j in range(3)]
    mv, r, y = body.M.createVecLeft(), body.K.createVecLeft(), body.K.createVecLeft()
    worst = dict.fromkeys(("second method", "symmetry", "R^T M theta", "relief equation"), 0.0)
    for n, (i, j) in enumerate(md.provenance["modal_derivatives"]["pairs"]):
        theta = md.vectors[n]
        rhs = B(em.vectors[i], em.vectors[j])
        rhs.scale(-2.0)
        dKs[j].mult(em.vectors[i], y)        # (∂K/∂q_j) φ_i, second method
        y.scale(-1.0)
        worst["second method"] = max(worst["second method"], _rel(y.getArray(), rhs.getArray()))
        dKs[i].mult(em.vectors[j], r)        # (∂K/∂q_i) φ_j: static derivatives are symmetric
        r.scale(-1.0)
        worst["symmetry"] = max(worst["symmetry"], _rel(r.getArray(), y.getArray()))
        body.M.mult(theta, mv)
        worst["R^T M theta"] = max(worst["R^T M theta"],                          # Buckens: RᵀMθ = 0
                                   np.abs(rigid.dot(mv)).max() / math.sqrt(theta.dot(mv)))
        # K θ = (I − M R Rᵀ) p: the inertia-relief equation
        coefficients = rigid.dot(rhs)
        for c, rv in zip(coefficients, rigid.vectors):
            body.M.mult(rv, mv)
            rhs.axpy(-c, mv)
        body.K.mult(theta, r)
        worst["relief equation"] = max(worst["relief equation"], _rel(r.getArray(), rhs.getArray()))
    print("free modal derivatives:", worst)
    assert worst["second method"] < 1e-9 and worst["symmetry"] < 1e-9
    assert worst["R^T M theta"] < 1e-10 and worst["relief equation"] < 1e-8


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
    assert m_err < 1e-10 and k_err < 1e-10
    for i in range(9):                                    # rigid and eigen vectors passed through untouched
        assert out.vectors[i].equal(base.vectors[i])
    G = gram(list(out.vectors), body.M)                   # every extra lies in the span (M-projection)
    mv = body.M.createVecLeft()
    for v in md.vectors:
        body.M.mult(v, mv)
        c = np.linalg.solve(G, out.dot(mv))
        left = out.combine(c)
        left.axpy(-1.0, v)
        assert left.norm() < 1e-10 * v.norm(), left.norm() / v.norm()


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


def test_nomo_reduce_writes_second_order_tensors_and_modal_derivatives(tmp_path):
    red = reduce_body(_bar_body(modal_derivatives=2))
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
    assert back.attr("/second_order", "k1_relative_difference") < 1e-10
    # The file's model C against the full SVK force on the pipeline's modes.
    q = np.linspace(-1.0, 1.0, m) * 0.02 * 0.4 / max(v.norm(PETSc.NormType.NORM_INFINITY) for v in red.modes.vectors)
    u = red.modes.combine(q)
    full = red.modes.dot(SVKOperator(red.model.eb).internal_force(u))
    k2, k3 = back["/second_order/k2"], back["/second_order/k3"]
    f = (back["/reduced/stiffness"] @ q + np.einsum("aij,i,j->a", k2, q, q)
         + np.einsum("aijk,i,j,k->a", k3, q, q, q))
    assert _rel(f, full) < 1e-9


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
import json, numpy as np
from mpi4py import MPI
from reduction.modal_derivatives import modal_derivatives
from reduction.reduced_svk import reduced_svk
from reduction.static_modes import inertia_relief_modes
from reduction.unit_loads import unit_loads
from reference.quadrature_gradients import QuadratureGradients
from reference.svk_expansion import QuadraticForce
from tests.reduction.bodies import bar
b = bar()
loads = unit_loads({"end1": b.interfaces["end1"]}, ("Fx", "Fy", "Fz"))
ir = inertia_relief_modes(b.K, b.M, loads, coords=b.coords)
red = reduced_svk(QuadratureGradients(b.eb), ir.vectors, MPI.COMM_WORLD)
md = modal_derivatives(b.K, b.M, ir.subset([0, 1]), QuadraticForce(b.eb), free=True, coords=b.coords)
motion = [b.interfaces["end1"].motion(v).tolist() for v in md.vectors]
if MPI.COMM_WORLD.rank == 0:
    print("RESULT" + json.dumps({"k2": red.k2.tolist(), "k3": red.k3.tolist(), "motion": motion}))
"""


def _result(out: str) -> dict:
    line = [s for s in out.splitlines() if s.startswith("RESULT")][-1]
    return {k: np.array(v) for k, v in json.loads(line[len("RESULT"):]).items()}


@pytest.mark.skipif(comm.size > 1, reason="compares a serial run with a 2-rank one")
def test_second_order_terms_same_on_1_and_2_ranks():
    one, two = (_result(run_python(SNIPPET, ranks=r).stdout) for r in (1, 2))
    for key in ("k2", "k3", "motion"):
        err = _rel(two[key], one[key])
        print(f"{key}: 1 vs 2 ranks {err:.1e}")
        assert err < 1e-9, (key, err)
