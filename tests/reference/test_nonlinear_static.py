"""Geometrically nonlinear statics (St. Venant–Kirchhoff, load stepping, Newton) against the elastica.

References (independent of this code): the elastica table of a cantilever
under a dead tip load (shared notes, references.md), its small-load
perturbation series derived below, the roll-up of a cantilever under a
follower end moment (a circle of radius EI/M), and exact properties of the
rigid fit (rigid fields are recovered exactly, its derivative equals finite
differences).

The example case is a 1 m × 10 × 10 mm steel bar (L/h = 100, ν = 0) of
20 × 1 × 1 Q2 hexahedra. Mesh convergence measured at α = 2 / α = 6
(error of w/L, u/L, θ against the table):
    10 elements: −3.0 / −6.0 / −2.4 %   and  −4.0 / −8.5 / −2.7 %
    20 elements: −0.23 / −0.45 / −0.16 % and −0.34 / −0.72 / −0.19 %
    40 elements: −0.01 / −0.02 / −0.01 % and −0.01 / −0.03 / −0.01 %
(about h⁴), so 20 elements meet the 2 % tolerance with a factor 3 to spare.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import run_nomo, run_nomo_json

CASE = "examples/reference/elastica.toml"
E, H, L = 210e9, 0.01, 1.0
EI = E * H**4 / 12                      # 175 N m²
P_CASE = 350.0                          # N: α = P L²/EI = 2
# notes/references.md, elastica: α -> (w/L, u/L, θ)
ELASTICA = {1: (0.30172, 0.05643, 0.46135), 2: (0.49346, 0.16064, 0.78175),
            3: (0.60325, 0.25442, 0.98602), 6: (0.74457, 0.43459, 1.28370)}
TOL = 0.02


def _tip_wu_theta(u, rot):
    """(w/L, u/L, θ) from the tip translation (m) and rotation vector (rad): load +y, beam along +z."""
    return u[1] / L, -u[2] / L, -rot[0]


def _check_elastica(alpha, u, rot, where):
    got = _tip_wu_theta(u, rot)
    for name, g, ref in zip(("w/L", "u/L", "theta"), got, ELASTICA[alpha]):
        assert g == pytest.approx(ref, rel=TOL), f"{where}: alpha = {alpha}: {name} = {g:.5f}, elastica {ref}"


def _h5(path):
    from reference.results import read_results

    return read_results(str(path))


@pytest.fixture(scope="module")
def alpha2(tmp_path_factory):
    out = tmp_path_factory.mktemp("elastica") / "alpha2.h5"
    return run_nomo_json(["reference", CASE, "-o", out]), out


# ---------------------------------------------------------------- elastica
def test_elastica_alpha_2_and_1(alpha2):
    """α = 2 at the end and α = 1 at load step 5/10 (the stored history), within 2 % of the elastica."""
    summary, path = alpha2
    tip = summary["interfaces"]["tip"]
    print("alpha = 2: Newton iterations per step", summary["newton_iterations"])
    _check_elastica(2, tip["u"], tip["rot"], "final step")
    assert summary["load_factor"] == 1.0 and summary["steps"] == 10 and summary["step_cuts"] == 0
    assert max(summary["newton_iterations"]) < 10, summary["newton_iterations"]
    res = _h5(path)
    assert np.allclose(res["steps"]["load_factor"], np.arange(1, 11) / 10)
    h_u, h_rot = res["interfaces"]["tip"]["u"], res["interfaces"]["tip"]["rot"]
    assert h_u.shape == (10, 3) and h_rot.shape == (10, 3)
    _check_elastica(1, h_u[4], h_rot[4], "load step 5/10")
    # The clamped root does not move; the tip's out-of-plane motion is round-off.
    root = res["interfaces"]["root"]
    assert np.abs(root["u"]).max() < 1e-14 and np.abs(root["rot"]).max() < 1e-12
    assert np.abs(h_u[:, 0]).max() < 1e-10 and np.abs(h_rot[:, 1:]).max() < 1e-10
    assert list(res["extra"]["newton_iterations"]) == summary["newton_iterations"]
    assert all(r <= t for r, t in zip(summary["final_residuals"], [1e-3] * 10))


def test_elastica_alpha_6_and_3(tmp_path):
    """α = 6 (load_factor 3, 20 steps; α = 3 at step 10), within 2 %; Newton < 10 iterations per step."""
    summary = run_nomo_json(["reference", CASE, "-o", tmp_path / "a6.h5",
                             "--set", "analysis.load_factor=3", "--set", "analysis.steps=20"])
    print("alpha = 6: Newton iterations per step", summary["newton_iterations"])
    tip = summary["interfaces"]["tip"]
    _check_elastica(6, tip["u"], tip["rot"], "final step")
    res = _h5(tmp_path / "a6.h5")
    assert res["steps"]["load_factor"][9] == pytest.approx(1.5)
    _check_elastica(3, res["interfaces"]["tip"]["u"][9], res["interfaces"]["tip"]["rot"][9], "step 10/20")
    assert max(summary["newton_iterations"]) < 10, summary["newton_iterations"]


def test_interface_support_gives_the_same_elastica(tmp_path, alpha2):
    """The root held by Bᵀu = 0 (linear constraints on the fit) instead of Dirichlet.

    The root patch barely turns, so the linear constraint is accurate; the
    patch may warp, which changes w by O((h/L)²): measured 5e-7 relative.
    """
    case = tmp_path / "iface.toml"
    case.write_text(open(CASE).read().replace('kind = "dirichlet"', 'kind = "interface"'))
    summary = run_nomo_json(["reference", case, "-o", tmp_path / "i.h5"])
    tip = summary["interfaces"]["tip"]
    _check_elastica(2, tip["u"], tip["rot"], "interface support")
    w_dirichlet = alpha2[0]["interfaces"]["tip"]["u"][1]
    assert tip["u"][1] == pytest.approx(w_dirichlet, rel=1e-4)
    root = summary["interfaces"]["root"]
    assert max(map(abs, root["u"] + root["rot"])) < 1e-12


def test_small_loads_approach_the_linear_solution(tmp_path):
    """w_nl/w_lin → 1 as α → 0, with the elastica's leading correction.

    Perturbation of θ'' = −α cos θ, θ(0) = 0, θ'(1) = 0 (s = arc length / L):
    θ = α(s − s²/2) + α³θ₃ + ..., w/L = ∫ sin θ ds = α/3 − (4/105) α³ + O(α⁵),
    u/L = ∫ (1 − cos θ) ds = α²/15 + O(α⁴); so 1 − w_nl/w_lin = (4/35) α².
    Against the same mesh's linear solution the discretisation cancels to
    first order. The O(α⁴) remainder is ~0.2 % of the correction at α = 0.1
    (from the table at α = 0.5: 5 %, scaling with α²), the FE error of the
    correction ~0.5 %: 3 % tolerance. At α = 0.02 the ratio is 1 to 5e-5.
    """
    lin = run_nomo_json(["reference", CASE, "-o", tmp_path / "lin.h5", "--set", 'analysis.type="linear_static"'])
    w_lin_unit = lin["interfaces"]["tip"]["u"][1] / P_CASE          # m/N
    deviation = {}
    for alpha in (0.1, 0.02):
        lf = alpha / 2
        nl = run_nomo_json(["reference", CASE, "-o", tmp_path / f"nl{alpha}.h5",
                            "--set", f"analysis.load_factor={lf}", "--set", "analysis.steps=1"])
        w, u, _ = _tip_wu_theta(nl["interfaces"]["tip"]["u"], nl["interfaces"]["tip"]["rot"])
        ratio = w * L / (w_lin_unit * lf * P_CASE)
        deviation[alpha] = 1 - ratio
        assert abs(ratio - 1) < 2e-3, f"alpha = {alpha}: w_nl / w_lin = {ratio}"
        assert u == pytest.approx(alpha**2 / 15, rel=0.01), f"alpha = {alpha}: u/L = {u}, series {alpha**2 / 15}"
        assert nl["newton_iterations"][0] < 10
    assert deviation[0.1] == pytest.approx(4 / 35 * 0.1**2, rel=0.03)
    assert deviation[0.02] == pytest.approx(4 / 35 * 0.02**2, rel=0.03)
    assert abs(deviation[0.02]) < 1e-4


@pytest.mark.mpi
def test_two_ranks_match_one(tmp_path, alpha2):
    two = run_nomo_json(["reference", CASE, "-o", tmp_path / "two.h5"], ranks=2)
    assert two["ranks"] == 2
    a = np.array(alpha2[0]["interfaces"]["tip"]["u"] + alpha2[0]["interfaces"]["tip"]["rot"])
    b = np.array(two["interfaces"]["tip"]["u"] + two["interfaces"]["tip"]["rot"])
    # Newton stops at the residual's round-off floor (‖δu‖/‖u‖ ~ 1e-11 there): 1e-8 is solver tolerance.
    assert np.abs(b - a).max() < 1e-8 * np.abs(a).max(), (a, b)
    assert two["newton_iterations"] == alpha2[0]["newton_iterations"]


# ---------------------------------------------------------------- failure and input errors
def test_hopeless_case_raises_convergence_error_with_history(tmp_path):
    """α = 200 in one step with 3 iterations: ConvergenceError naming the step, λ and the residuals."""
    proc = run_nomo(["reference", CASE, "-o", tmp_path / "bad.h5", "--set", "analysis.steps=1",
                     "--set", "analysis.max_iterations=3", "--set", "analysis.max_step_cuts=0",
                     "--set", "analysis.load_factor=100"], check=False)
    assert proc.returncode == 1, proc.stderr
    msg = proc.stderr
    assert "nonlinear static did not converge at load step 1/1 (λ = 100)" in msg, msg
    assert "residual history" in msg and "Try more steps" in msg, msg
    history = msg.split("residual history ")[1].split(". Try")[0].split(", ")
    assert len(history) >= 2 and all(float(h) > 0 for h in history), history
    assert not (tmp_path / "bad.h5").exists()
    # With step cuts allowed, the message says how far cutting went.
    proc = run_nomo(["reference", CASE, "-o", tmp_path / "bad.h5", "--set", "analysis.steps=2",
                     "--set", "analysis.max_iterations=2", "--set", "analysis.max_step_cuts=2"], check=False)
    assert proc.returncode == 1
    assert "at load step 1/2 (λ = 0.125 after 2 step cut(s)" in proc.stderr, proc.stderr


@pytest.mark.parametrize("setting, fragment", [
    ("analysis.steps=0", "steps = 0: must be a whole number >= 1"),
    ("analysis.line_search=\"wolfe\"", "line_search = 'wolfe': must be one of none, backtrack, energy"),
    ("analysis.stepz=3", "unknown option 'stepz' for nonlinear_static (options: steps,"),
])
def test_bad_options_name_the_option(tmp_path, setting, fragment):
    proc = run_nomo(["reference", CASE, "-o", tmp_path / "x.h5", "--set", setting], check=False)
    assert proc.returncode == 2 and fragment in proc.stderr, proc.stderr


# ---------------------------------------------------------------- follower loads
def _rollup_case(tmp_path, size):
    """The bar with a follower end moment M = 2πEI/L about x (closes it into a circle at λ = 1)."""
    text = open(CASE).read().replace("force = [0.0, 350.0, 0.0]",
                                     f"moment = [{2 * math.pi * EI / L!r}, 0.0, 0.0]\nfollower = true")
    text = text.replace("size = 0.05", f"size = {size}")
    case = tmp_path / "rollup.toml"
    case.write_text(text)
    return case


def _circle(fraction):
    """Exact tip (y, z displacement, rotation) of the roll-up at load fraction f, with SVK's softening.

    Radius ρ = EI/M' with M'(κ) = EIκ(1 − 0.3κ²h²) for SVK at ν = 0 (fibre
    stretch 1 + ε + κy, axial force zero: ε = −κ²h²/8; the cubic term of
    P = λ_f E (λ_f² − 1)/2 gives −0.3κ²h²): 1.2e-3 at the full circle.
    """
    kappa = 2 * math.pi * fraction / L
    kappa *= 1 + 0.3 * (kappa * H) ** 2
    phi = kappa * L
    return -(1 - math.cos(phi)) / kappa, math.sin(phi) / kappa - L, phi


@pytest.fixture(scope="module")
def half_rollup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rollup")
    case = _rollup_case(tmp, 0.025)
    return case, run_nomo_json(["reference", case, "-o", tmp / "r.h5", "--set", "analysis.load_factor=0.5"])


def test_follower_moment_rolls_half_a_circle(half_rollup):
    """λ = 1/2 of M = 2πEI/L: a half circle, tip at y = −2ρ, z = 0, turned by π (about +x).

    40 elements: Q2 hexahedra lock in membrane when an element's arc is wide
    (the roll-up's rotation error at the full circle: 35 %, 6.5 %, 0.35 % at
    10, 20, 40 elements); at 40 elements and half the circle measured
    0.12 %: tolerance 0.5 %. The rotation vector passes π here, so its
    branch is followed from step to step (|rot| > π is not wrapped).
    """
    s = half_rollup[1]
    print("roll-up: Newton iterations per step", s["newton_iterations"])
    y, z, phi = _circle(0.5)
    tip = s["interfaces"]["tip"]
    assert tip["rot"][0] == pytest.approx(phi, rel=5e-3)
    assert tip["u"][1] == pytest.approx(y, rel=5e-3) and tip["u"][2] == pytest.approx(z, rel=5e-3)
    assert max(s["newton_iterations"]) <= 12


@pytest.mark.mpi
def test_follower_moment_two_ranks_match_one(tmp_path):
    """Follower loads rotate owned node blocks and fit patches by Vec dots: 2 ranks give the 1-rank state.

    A quarter circle on the 20-element bar in 5 steps keeps both runs to seconds.
    """
    case = _rollup_case(tmp_path, 0.05)
    args = ["reference", case, "-o", tmp_path / "r.h5", "--set", "analysis.load_factor=0.25", "--set", "analysis.steps=5"]
    one, two = run_nomo_json(args), run_nomo_json(args, ranks=2)
    assert two["ranks"] == 2 and one["interfaces"]["tip"]["rot"][0] > 1.4   # turned by ~π/2
    a = np.array(one["interfaces"]["tip"]["u"] + one["interfaces"]["tip"]["rot"])
    b = np.array(two["interfaces"]["tip"]["u"] + two["interfaces"]["tip"]["rot"])
    assert np.abs(b - a).max() < 1e-8 * np.abs(a).max(), (a, b)


@pytest.mark.slow
def test_follower_moment_closes_the_circle(tmp_path):
    """λ = 1: the tip comes back to the root, turned by 2π (80 elements: measured +0.14 % incl. SVK's 0.12 %)."""
    case = _rollup_case(tmp_path, 0.0125)
    s = run_nomo_json(["reference", case, "-o", tmp_path / "r.h5", "--set", "analysis.steps=20"])
    y, z, phi = _circle(1.0)
    tip = s["interfaces"]["tip"]
    assert tip["rot"][0] == pytest.approx(phi, rel=1e-3)
    assert abs(tip["u"][1] - y) < 2e-3 * L and abs(tip["u"][2] - z) < 2e-3 * L


# ---------------------------------------------------------------- building blocks, in process
@pytest.fixture(scope="module")
def model():
    from mpi4py import MPI

    from reference.case import load_case
    from reference.model import build_model

    return build_model(load_case(CASE), MPI.COMM_WORLD)


def _field(model, fn):
    """Vec of u(X) = fn(X) at the owned nodes, X (n, 3) in m."""
    from reference import dolfinx_compat as dfx

    X = model.eb.owned_node_coordinates()
    v = dfx.new_petsc_vec(model.eb.V)
    v.setArray(fn(X).reshape(-1))
    return v


def test_rigid_fit_recovers_a_large_rigid_motion_exactly(model):
    from reference.finite_motion import PatchFit, rotation_matrix

    iface = model.interfaces["tip"]
    fit = PatchFit(model.eb, iface)
    phi = 2.5 * np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])    # 2.5 rad, oblique
    R0, t = rotation_matrix(phi), np.array([0.1, -0.3, 0.2])
    c = iface.centroid
    u = _field(model, lambda X: t + (X - c) @ (R0 - np.eye(3)).T)
    f = fit.fit(u)
    # Round-off: the 10 mm patch sits 1 m from the origin, so r = X − c keeps ~13 digits
    # (|c|/|r| = 200) and H ~ r² ~12: measured 3e-12 on R.
    assert np.abs(f.R - R0).max() < 1e-10
    assert np.abs(f.rotvec - phi).max() < 1e-10
    assert np.abs(f.mean - t).max() < 1e-12 and np.abs(f.translation - t).max() < 1e-12   # p = c here


def test_rigid_fit_linearises_to_the_linear_fit(model):
    """For small u the finite fit is Bᵀu to O(|u|²): the relative difference falls like ε = |u| / patch size."""
    from reference.finite_motion import PatchFit

    iface = model.interfaces["tip"]
    fit = PatchFit(model.eb, iface)
    rng = np.random.default_rng(1)
    base = H * rng.standard_normal((model.eb.owned_node_coordinates().shape[0], 3))
    errs = []
    for eps in (1e-3, 1e-4):
        u = _field(model, lambda X: eps * (base + np.cross([0.3, -0.2, 0.1], X)))
        lin = iface.motion(u)
        errs.append(np.abs(fit.fit(u).motion6 - lin).max() / np.abs(lin).max())
    assert errs[0] < 1e-2 and errs[0] / errs[1] == pytest.approx(10, rel=0.1), errs


def test_rotation_vector_branches():
    from reference.finite_motion import rotation_matrix, rotation_vector

    axis = np.array([0.0, 0.6, 0.8])
    for angle in (0.0, 1e-9, 0.3, math.pi - 1e-7, math.pi):
        got = rotation_vector(rotation_matrix(angle * axis))
        assert np.abs(rotation_matrix(got) - rotation_matrix(angle * axis)).max() < 1e-12
        assert np.linalg.norm(got) <= math.pi + 1e-12
    prev = np.zeros(3)
    for angle in np.linspace(0.0, 2.5 * math.pi, 31):     # through π and 2π: continuous
        prev = rotation_vector(rotation_matrix(angle * axis), prev)
        assert np.abs(prev - angle * axis).max() < 1e-9, (angle, prev)


def test_rotation_rows_are_the_derivative_of_the_fit(model):
    """ω = Wᵀdu against central differences of R(u + ε du) at a deformed, non-rigid state."""
    from reference.finite_motion import PatchFit, rotation_matrix, rotation_vector

    iface = model.interfaces["tip"]
    fit = PatchFit(model.eb, iface)
    rng = np.random.default_rng(2)
    n = model.eb.owned_node_coordinates().shape[0]
    R0 = rotation_matrix([1.2, 0.4, -0.3])
    c = iface.centroid
    noise, dirn = 1e-3 * rng.standard_normal((n, 3)), rng.standard_normal((n, 3))
    u = _field(model, lambda X: (X - c) @ (R0 - np.eye(3)).T + noise)
    du = _field(model, lambda X: dirn)
    f = fit.fit(u)
    omega = np.array([w.dot(du) for w in fit.rotation_rows(f)])
    eps = 1e-6
    plus, minus = u.copy(), u.copy()
    plus.axpy(eps, du)
    minus.axpy(-eps, du)
    fd = (rotation_vector(f.R.T @ fit.fit(plus).R) - rotation_vector(f.R.T @ fit.fit(minus).R)) / (2 * eps)
    assert np.abs(omega - fd).max() < 1e-6 * np.abs(omega).max(), (omega, fd)


def test_svk_forms(model):
    """f_int = dW/du (central differences); K_T(0) = the linear stiffness K; K_T(u) du = d f_int."""
    from reference.hyperelastic import SVKOperator

    op = SVKOperator(model.eb, model.dirichlet)
    rng = np.random.default_rng(3)
    n = model.eb.owned_node_coordinates().shape[0]
    u = _field(model, lambda X: 1e-2 * np.column_stack([0 * X[:, 0], X[:, 2] ** 2, -0.1 * X[:, 2] ** 3]))
    v = _field(model, lambda X: rng.standard_normal((n, 3)) * 1e-3)
    model.zero_dirichlet(u)
    model.zero_dirichlet(v)
    # Central differences: truncation O(ε²) (measured 5.7e-6 at ε = 1e-4, 5.7e-8 at 1e-5), round-off
    # ε_mach W / ε (3e-10 at ε = 1e-6).
    up, um = u.copy(), u.copy()
    up.axpy(1e-6, v)
    um.axpy(-1e-6, v)
    dW = (op.energy(up) - op.energy(um)) / 2e-6
    assert op.internal_force(u).dot(v) == pytest.approx(dW, rel=1e-8)
    eps = 1e-5
    up, um = u.copy(), u.copy()
    up.axpy(eps, v)
    um.axpy(-eps, v)
    Kv = v.duplicate()
    op.tangent(u).mult(v, Kv)
    dF = op.internal_force(up)
    dF.axpy(-1.0, op.internal_force(um))
    dF.scale(1 / (2 * eps))
    dF.axpy(-1.0, Kv)
    assert dF.norm() < 1e-6 * Kv.norm()
    zero = u.duplicate()
    zero.zeroEntries()
    K0 = op.tangent(zero)
    K0.axpy(-1.0, model.K)
    assert K0.norm() < 1e-10 * model.K.norm()


def test_follower_tangent_is_consistent(tmp_path):
    """The Newton step with the follower load stiffness (Woodbury, rank 3) solves J du = −r for the true J.

    At the converged roll-up state for λ = 0.1 (tip turned by 0.63 rad) the load
    is raised to λ = 0.11; r = R(u) and du from solve_linearised. Central
    differences (R(u + ε du) − R(u − ε du)) / 2ε = J du = −r up to O(ε²) when
    the tangent is consistent; without the load stiffness they differ by the
    follower term's share.
    """
    from mpi4py import MPI

    from reference import dolfinx_compat as dfx
    from reference.analyses.nonlinear_static import NonlinearStaticProblem
    from reference.case import load_case
    from reference.model import build_model
    from reference.newton import NewtonSolver

    model = build_model(load_case(str(_rollup_case(tmp_path, 0.05))), MPI.COMM_WORLD)
    problem = NonlinearStaticProblem(model)
    u = dfx.new_petsc_vec(model.eb.V)
    problem.lam = 0.1
    NewtonSolver(rtol=1e-9).solve(problem, u, reference=0.1 * problem.f_ref_norm)
    problem.lam = 0.11
    r = u.duplicate()
    problem.residual(u, r)

    def defect(eps):
        du = problem.solve_linearised(u, r)
        out = [u.duplicate(), u.duplicate()]
        for sign, rr in zip((1, -1), out):
            ue = u.copy()
            ue.axpy(sign * eps, du)
            problem.residual(ue, rr)
        out[0].axpy(-1.0, out[1])
        out[0].scale(1 / (2 * eps))
        out[0].axpy(1.0, r)
        return out[0].norm() / r.norm()

    consistent = [defect(1e-2), defect(1e-3)]
    problem.consistent = False
    neglected = defect(1e-3)
    print("relative defect of J du = -r: consistent", consistent, "load stiffness neglected", neglected)
    # Measured: 1.5e-3, 1.5e-5 (the O(ε²) of central differences) and 0.69 without the load stiffness.
    assert consistent[0] / consistent[1] == pytest.approx(100, rel=0.2), consistent
    assert consistent[1] < 1e-4 and neglected > 0.1, (consistent, neglected)


# ---------------------------------------------------------------- the Newton solver alone
class _Arctan:
    """R(u) = arctan(u) − c componentwise: full Newton diverges from |u₀ − root| ≳ 1.4, a line search converges."""

    def __init__(self, c):
        self.c = np.asarray(c, dtype=float)

    def residual(self, u, r):
        r.setArray(np.arctan(u.getArray(readonly=True)) - self.c)

    def solve_linearised(self, u, r):
        du = u.duplicate()
        with np.errstate(over="ignore", invalid="ignore"):   # the full-Newton run overflows on purpose
            du.setArray(-r.getArray(readonly=True) * (1 + u.getArray(readonly=True) ** 2))
        return du


def _vec(values):
    from petsc4py import PETSc

    v = PETSc.Vec().createSeq(len(values), comm=PETSc.COMM_SELF)
    v.setArray(np.asarray(values, dtype=float))
    return v


@pytest.mark.parametrize("line_search", ["backtrack", "energy"])
def test_newton_line_searches_rescue_a_diverging_newton(line_search):
    from reference.newton import NewtonFailure, NewtonSolver

    problem, start = _Arctan([0.0, 0.1, -0.2]), [3.0, -2.0, 2.5]
    with pytest.raises(NewtonFailure) as info:
        NewtonSolver(rtol=1e-12, max_iterations=25).solve(problem, _vec(start))
    assert len(info.value.history) >= 2 and "residual history" in str(info.value)
    u = _vec(start)
    res = NewtonSolver(rtol=1e-12, max_iterations=25, line_search=line_search).solve(problem, u)
    assert np.allclose(u.getArray(), np.tan(problem.c), atol=1e-12)
    assert res.iterations < 15 and res.residual <= res.tolerance
    # Near the root the full step is taken: quadratic convergence at the end.
    h = res.residual_history
    assert h[-1] < 1e-12 * h[0] and h[-2] < 1e-3 * h[0]


def test_newton_rejects_bad_settings():
    from meshes.errors import InputError
    from reference.newton import NewtonSolver

    with pytest.raises(InputError, match="max_iterations = 0"):
        NewtonSolver(max_iterations=0)
    with pytest.raises(InputError, match="line_search = 'wolfe'"):
        NewtonSolver(line_search="wolfe")
    with pytest.raises(InputError, match="rtol = 0 and atol = 0"):
        NewtonSolver(rtol=0.0, atol=0.0)
