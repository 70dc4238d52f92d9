"""Geometrically nonlinear statics (St. Venant–Kirchhoff, load stepping, Newton) against the elastica.

References (independent of this code): the elastica of a cantilever under a
dead tip load — with s the arc length / L and α = P L²/EI, θ'' = −α cos θ,
θ(0) = 0, θ'(1) = 0, tip deflection w/L = ∫₀¹ sin θ ds, retreat
u/L = ∫₀¹ (1 − cos θ) ds, tip rotation θ(1), whose elliptic-integral
solution gives the table ELASTICA below to 5 digits (a collocation solution
of the boundary-value problem reproduces every entry) —, its small-load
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
(about h⁴: the error falls 13× and 20× per halving, as Q2's O(h⁴) compliance
error predicts), so 20 elements meet the 2 % tolerance with a factor 3 to spare.

Round-off (tests marked ``roundoff``). The bar's K has κ = 5.6e9 (computed,
fixture ``stiffness``; tests/reference/conditioning.py's closed form gives
7.2e9). A converged Newton state is the zero of the computed residual, so
its error is set by the residual, not by the linear solves (those only steer
the iteration): ‖u − u*‖ ≤ ‖R(u)‖ / λ_min(K_T), with ‖R(u)‖ at most the final
residual plus the residual's own round-off, the floor 4ε‖K‖∞‖u‖∞ that Newton
stops at (reference/analyses/nonlinear_static.py). λ_min(K_T) is taken as
λ_min(K) = 5.7 N/m (EI(βL)⁴/(NL³) = 5.9), with SAFETY for the deformed
tangent and for rotations (rad) beside displacements (m).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import run_nomo, run_nomo_json
from tests.reference.conditioning import computed_extremes
from tests.tolerances import EPS, SAFETY, gamma, sum_bound

CASE = "examples/reference/elastica.toml"
E, H, L = 210e9, 0.01, 1.0
EI = E * H**4 / 12                      # 175 N m²
P_CASE = 350.0                          # N: α = P L²/EI = 2
# The elastica (module docstring): α -> (w/L, u/L, θ)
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
def stiffness():
    """(‖K‖∞, λ_min(K)) of the example bar's linear stiffness (N/m; module docstring)."""
    from mpi4py import MPI
    from petsc4py import PETSc

    from reference.case import load_case
    from reference.model import build_model

    K = build_model(load_case(CASE), MPI.COMM_WORLD).K
    return K.norm(PETSc.NormType.INFINITY), computed_extremes(K)[1]


def newton_state_bound(final_residual: float, u_max: float, stiffness) -> float:
    """Bound (m, rad) on a converged Newton state's error: (‖R‖ + 4ε‖K‖∞‖u‖∞)/λ_min, SAFETY (module docstring)."""
    k_inf, lam_min = stiffness
    return SAFETY * (final_residual + 4 * EPS * k_inf * u_max) / lam_min


@pytest.fixture(scope="module")
def alpha2(tmp_path_factory):
    out = tmp_path_factory.mktemp("elastica") / "alpha2.h5"
    return run_nomo_json(["reference", CASE, "-o", out]), out


# ---------------------------------------------------------------- elastica
@pytest.mark.roundoff
def test_elastica_alpha_2_and_1(alpha2, stiffness):
    """α = 2 at the end and α = 1 at load step 5/10 (the stored history), within 2 % of the elastica."""
    summary, path = alpha2
    tip = summary["interfaces"]["tip"]
    print("alpha = 2: Newton iterations per step", summary["newton_iterations"])
    _check_elastica(2, tip["u"], tip["rot"], "final step")
    assert summary["load_factor"] == 1.0 and summary["steps"] == 10 and summary["step_cuts"] == 0
    assert max(summary["newton_iterations"]) < 10, summary["newton_iterations"]
    res = _h5(path)
    # λ_k = k/10, exact to the rounding of at most 10 increments of Σ|Δλ| ≤ 1 (a wrong step is 0.1 off).
    assert np.allclose(res["steps"]["load_factor"], np.arange(1, 11) / 10, rtol=0, atol=sum_bound(10, 1.0))
    h_u, h_rot = res["interfaces"]["tip"]["u"], res["interfaces"]["tip"]["rot"]
    assert h_u.shape == (10, 3) and h_rot.shape == (10, 3)
    _check_elastica(1, h_u[4], h_rot[4], "load step 5/10")
    # The clamped root does not move: its nodes are exactly 0, so is its mean (bitwise), and its rotation is
    # the polar factor of the exactly symmetric H = ∫ r rᵀ dA, the identity to the O(ε) of a 3 × 3 SVD:
    # ‖δR‖ ≤ 2‖δH‖/(σ₂ + σ₃) (the polar factor's perturbation bound, Higham, Functions of Matrices,
    # ch. 8) with ‖δH‖ ≤ γ₉‖H‖, σ₁ = σ₂ and σ₃ = 0 (a flat square patch): 2γ₉ (4e-15 rad), SAFETY for
    # the SVD's own backward error.
    root = res["interfaces"]["root"]
    assert np.abs(root["u"]).max() == 0.0
    assert np.abs(root["rot"]).max() <= SAFETY * 2 * gamma(9)
    # The tip's out-of-plane motion is 0 in exact arithmetic (mirror symmetry of mesh and load, ν = 0); the
    # out-of-plane bending mode is as soft as the in-plane one, so round-off in the residual moves it by at
    # most the converged state's error (module docstring): ~5e-5 m against a 0.49 m deflection, so an
    # asymmetric term of 1e-4 of the response still shows. Seen: 3e-15 m, 6e-14 rad.
    u_max = np.abs(h_u).max()
    bound = newton_state_bound(max(summary["final_residuals"]), u_max, stiffness)
    assert np.abs(h_u[:, 0]).max() <= bound and np.abs(h_rot[:, 1:]).max() <= bound
    assert list(res["extra"]["newton_iterations"]) == summary["newton_iterations"]
    # Newton converged to the round-off floor of the residual, 4ε‖K‖∞‖u‖∞ (3e-5 N at the last step; the
    # rtol part, 1e-9 of the load, is below it), not merely to some small number: SAFETY above that floor,
    # far below the 350 N load that an unconverged step leaves a fraction of.
    floor = 4 * EPS * stiffness[0] * u_max
    assert all(r <= SAFETY * floor for r in summary["final_residuals"]), (summary["final_residuals"], floor)


def test_elastica_alpha_6_and_3(tmp_path):
    """α = 6 (load_factor 3, 20 steps; α = 3 at step 10), within 2 %; Newton < 10 iterations per step."""
    summary = run_nomo_json(["reference", CASE, "-o", tmp_path / "a6.h5",
                             "--set", "analysis.load_factor=3", "--set", "analysis.steps=20"])
    print("alpha = 6: Newton iterations per step", summary["newton_iterations"])
    tip = summary["interfaces"]["tip"]
    _check_elastica(6, tip["u"], tip["rot"], "final step")
    res = _h5(tmp_path / "a6.h5")
    # λ = 3·10/20, to the rounding of its 10 increments (Σ|Δλ| = 1.5).
    assert res["steps"]["load_factor"][9] == pytest.approx(1.5, rel=0, abs=sum_bound(10, 1.5))
    _check_elastica(3, res["interfaces"]["tip"]["u"][9], res["interfaces"]["tip"]["rot"][9], "step 10/20")
    assert max(summary["newton_iterations"]) < 10, summary["newton_iterations"]


def test_interface_support_gives_the_same_elastica(tmp_path, alpha2):
    """The root held by Bᵀu = 0 (linear constraints on the fit) instead of Dirichlet.

    The root patch barely turns, so the linear constraint is accurate; the
    patch may warp, which changes w by O((h/L)²) = 1e-4 (h = 10 mm, the
    section): the tolerance (seen: 5e-7).
    """
    case = tmp_path / "iface.toml"
    case.write_text(open(CASE).read().replace('kind = "dirichlet"', 'kind = "interface"'))
    summary = run_nomo_json(["reference", case, "-o", tmp_path / "i.h5"])
    tip = summary["interfaces"]["tip"]
    _check_elastica(2, tip["u"], tip["rot"], "interface support")
    w_dirichlet = alpha2[0]["interfaces"]["tip"]["u"][1]
    assert tip["u"][1] == pytest.approx(w_dirichlet, rel=1e-4)
    root = summary["interfaces"]["root"]
    # Bᵀu = 0 is restored by the Schur step of every Newton correction, to the rounding of sums over the
    # patch's 27 DOFs (no κ: the correction uses the same computed solve), Σ|c_i||u_i| ≤ ‖c‖₁ max|u|,
    # with ‖c‖₁ = 1 (translation) and ≤ (H/2)·A/J_xx = 6/H m⁻¹ (rotation), max|u| ≤ the
    # tip's; the corrections' errors add over the run's iterations. The finite fit's mean is that linear
    # mean, and its rotation the polar factor of a symmetric H then: the same order. SAFETY for the
    # corrections' intermediate terms. ~2e-12 m, 1e-9 rad; a missing Schur step leaves O(1e-7) of |w|.
    n_it, w = sum(summary["newton_iterations"]), abs(tip["u"][1])
    assert max(map(abs, root["u"])) <= SAFETY * n_it * sum_bound(27, w)
    assert max(map(abs, root["rot"])) <= SAFETY * n_it * sum_bound(27, 6 / H * w)


def test_small_loads_approach_the_linear_solution(tmp_path):
    """w_nl/w_lin → 1 as α → 0, with the elastica's leading correction.

    Perturbation of θ'' = −α cos θ, θ(0) = 0, θ'(1) = 0 (s = arc length / L):
    θ = α(s − s²/2) + α³θ₃ + ..., w/L = ∫ sin θ ds = α/3 − (4/105) α³ + O(α⁵),
    u/L = ∫ (1 − cos θ) ds = α²/15 + O(α⁴); so 1 − w_nl/w_lin = (4/35) α².
    Against the same mesh's linear solution the discretisation cancels to
    first order. The O(α⁴) remainder is ~0.2 % of the correction at α = 0.1
    (from the table at α = 0.5: 5 %, scaling with α²), the FE error of the
    correction ~0.5 %: 3 % tolerance. At α = 0.02 the ratio is 1 to 5e-5.

    Round-off is NOT bounded below these tolerances: the 3 % of the α = 0.02
    correction is 1.4e-6 of w, while the a-priori round-off of w is up to
    β·κ = 1.2e-3 (tolerances.BACKWARD, κ = 5.6e9) for w_lin, and the converged
    Newton state's (module docstring) ~2e-5 of w. Both runs apply nearly the
    same matrix to the same load, so their errors largely cancel in the ratio
    (seen: far below 1e-6), but that is not a bound.
    """
    # the same case as linear_static (which takes no [analysis] options: the elastica's steps go)
    text = open(CASE).read()
    linear_case = tmp_path / "elastica_linear.toml"
    linear_case.write_text(text[:text.index("[analysis]")] + '[analysis]\ntype = "linear_static"\n')
    lin = run_nomo_json(["reference", linear_case, "-o", tmp_path / "lin.h5"])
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
@pytest.mark.roundoff
def test_two_ranks_match_one(tmp_path, alpha2, stiffness):
    two = run_nomo_json(["reference", CASE, "-o", tmp_path / "two.h5"], ranks=2)
    assert two["ranks"] == 2
    a = np.array(alpha2[0]["interfaces"]["tip"]["u"] + alpha2[0]["interfaces"]["tip"]["rot"])
    b = np.array(two["interfaces"]["tip"]["u"] + two["interfaces"]["tip"]["rot"])
    # Two converged Newton states of the same discrete problem: each within the state bound of the module
    # docstring (its final residual plus the residual floor, over λ_min), ~1e-5 m of a 0.78 m motion; a
    # partition error in f_int or in the fit's dots moves the state by O(1e-2) and more. Seen: 1e-13.
    u_max = np.abs(a[:3]).max()
    bound = sum(newton_state_bound(r["final_residuals"][-1], u_max, stiffness) for r in (alpha2[0], two))
    assert np.abs(b - a).max() <= bound, (a, b, bound)
    # Equal iteration counts are no exact round-off claim: convergence is quadratic, so the residual before
    # the last iterate is ≥ 1e3× the tolerance (0.06 N vs 3e-5 N) and the last ≤ 1/6 of it — far apart
    # compared with the 1e-12-relative difference of the two partitions' residuals.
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
@pytest.mark.roundoff
def test_follower_moment_two_ranks_match_one(tmp_path, stiffness):
    """Follower loads rotate owned node blocks and fit patches by Vec dots: 2 ranks give the 1-rank state.

    A quarter circle on the 20-element bar in 5 steps keeps both runs to seconds.
    """
    case = _rollup_case(tmp_path, 0.05)
    args = ["reference", case, "-o", tmp_path / "r.h5", "--set", "analysis.load_factor=0.25", "--set", "analysis.steps=5"]
    one, two = run_nomo_json(args), run_nomo_json(args, ranks=2)
    assert two["ranks"] == 2 and one["interfaces"]["tip"]["rot"][0] > 1.4   # turned by ~π/2
    a = np.array(one["interfaces"]["tip"]["u"] + one["interfaces"]["tip"]["rot"])
    b = np.array(two["interfaces"]["tip"]["u"] + two["interfaces"]["tip"]["rot"])
    # As test_two_ranks_match_one: the same mesh, so the same ‖K‖∞ and λ_min (pure bending: K_T is K
    # rotated, no axial force to shift it). ~4e-5 of a 0.6 m motion; seen: 4e-14.
    u_max = np.abs(a[:3]).max()
    bound = sum(newton_state_bound(r["final_residuals"][-1], u_max, stiffness) for r in (one, two))
    assert np.abs(b - a).max() <= bound, (a, b, bound)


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


@pytest.mark.roundoff
def test_rigid_fit_recovers_a_large_rigid_motion_exactly(model):
    from reference.finite_motion import PatchFit, rotation_matrix

    iface = model.interfaces["tip"]
    fit = PatchFit(model.eb, iface)
    phi = 2.5 * np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])    # 2.5 rad, oblique
    R0, t = rotation_matrix(phi), np.array([0.1, -0.3, 0.2])
    c = iface.centroid
    u = _field(model, lambda X: t + (X - c) @ (R0 - np.eye(3)).T)
    f = fit.fit(u)
    # Exact in exact arithmetic; round-off. The 10 mm patch sits |c| = 1 m from the origin, so each r = X − c
    # carries the coordinates' rounding ε|c|, and H = I_r + ∫ u rᵀ dA − ū ⊗ ∫r dA (|u| ≤ u_max = |t| + 2|r|)
    # is off by ‖δH‖ ≤ 2ε|c|·u_max·A (the patch sums' own γ₂₇|u||r| A are 30× smaller). The polar factor
    # moves by ≤ 2‖δH‖/(σ₂ + σ₃) (Higham, Functions of Matrices, ch. 8), σ₁ = σ₂ = A H²/12, σ₃ = 0 (flat
    # patch): ‖δR‖ ≤ 48 ε|c| u_max / H² = 4e-11 (seen 1.7e-12). The rotation vector: ≤ 2× that at
    # 2.5 rad (the log map's gain θ/(2 sin(θ/2)) = 1.3). The mean: ∫r dA = O(ε|c|A), so ū − t is
    # 2ε|c| plus the dots' γ₂₇ u_max; SAFETY: 3e-14 m (seen 1e-15). A fit that is not exact for rigid
    # fields (a linearised rotation, a wrong centroid) is off by O(|φ|²) or O(|t|).
    u_max = np.linalg.norm(t) + 2 * math.sqrt(2) * H / 2
    dR = 48 * EPS * np.linalg.norm(c) * u_max / H**2
    assert np.abs(f.R - R0).max() <= dR
    assert np.abs(f.rotvec - phi).max() <= 2 * dR
    dt = SAFETY * (2 * EPS * np.linalg.norm(c) + sum_bound(27, u_max))
    assert np.abs(f.mean - t).max() <= dt and np.abs(f.translation - t).max() <= dt   # p = c here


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


@pytest.mark.roundoff
def test_rotation_vector_branches():
    from reference.finite_motion import rotation_matrix, rotation_vector

    axis = np.array([0.0, 0.6, 0.8])
    # Round trips through Rodrigues' formula and Shepperd's quaternion (both backward stable at every angle,
    # π included): entries of size ≤ 1 from ≤ 5-term sums whose terms are ≤ |φ| ≤ π, SAFETY for sin, cos,
    # sqrt and atan2: 3.5e-14; the principal value's norm is 2·atan2(s, w) ≤ π to 3 roundings. A branch
    # that were ill conditioned near π (θ = acos((tr R − 1)/2)) errs by √ε ~ 1e-8 there.
    for angle in (0.0, 1e-9, 0.3, math.pi - 1e-7, math.pi):
        got = rotation_vector(rotation_matrix(angle * axis))
        assert np.abs(rotation_matrix(got) - rotation_matrix(angle * axis)).max() <= SAFETY * sum_bound(5, math.pi)
        assert np.linalg.norm(got) <= math.pi + sum_bound(3, math.pi)
    prev = np.zeros(3)
    for angle in np.linspace(0.0, 2.5 * math.pi, 31):     # through π and 2π: continuous
        prev = rotation_vector(rotation_matrix(angle * axis), prev)
        # the same round trip, plus 2πk added to a vector of size ≤ angle: SAFETY·γ₅(angle + π); a jump
        # to the wrong branch is 2π.
        assert np.abs(prev - angle * axis).max() <= SAFETY * sum_bound(5, angle + math.pi), (angle, prev)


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
    # Truncation (theory): central differences err by O((ε|du|/r)²) relative, ε|du| ~ 1e-6 m on a patch of
    # radius r = 5 mm: ~4e-8. Round-off: the coordinates' rounding is the same in both fits (it cancels);
    # what does not is the patch sums' γ₂₇|u||r| A, a rotation error ≤ 24γ₂₇ u/(√2 H) ~ 2e-13 with
    # |u| ~ 2 cm at the patch, over 2ε: 1e-7 rad/m against |ω| ~ 1e2: 1e-9. 1e-6 covers both with room;
    # rotation rows that are not the fit's derivative (a linearised W) are off by O(|φ| = 1.3).
    assert np.abs(omega - fd).max() < 1e-6 * np.abs(omega).max(), (omega, fd)


@pytest.mark.roundoff
def test_svk_forms(model):
    """f_int = dW/du (central differences); K_T(0) = the linear stiffness K; K_T(u) du = d f_int."""
    from petsc4py import PETSc

    from reference.hyperelastic import SVKOperator

    op = SVKOperator(model.eb, model.dirichlet)
    rng = np.random.default_rng(3)
    n = model.eb.owned_node_coordinates().shape[0]
    u = _field(model, lambda X: 1e-2 * np.column_stack([0 * X[:, 0], X[:, 2] ** 2, -0.1 * X[:, 2] ** 3]))
    v = _field(model, lambda X: rng.standard_normal((n, 3)) * 1e-3)
    model.zero_dirichlet(u)
    model.zero_dirichlet(v)
    n_cells = model.eb.mesh.topology.index_map(3).size_local
    k_inf, u_inf = model.K.norm(PETSc.NormType.INFINITY), u.norm(PETSc.NormType.INFINITY)
    # Terms of one f_int (or K_T) entry: 27 quadrature points (degree 2p = 4) × 3 (P:∇v) × ≤ 8 cells, of the
    # size of K u: |δf_i| ≤ γ_n ‖K‖∞‖u‖∞ (the rigorous sum bound; Newton's floor uses 4ε for the same).
    n_terms = 27 * 3 * 8
    df = gamma(n_terms) * k_inf * u_inf

    def pm(h):
        """u + h v and u − h v."""
        up, um = u.copy(), u.copy()
        up.axpy(h, v)
        um.axpy(-h, v)
        return up, um

    # f_int·v = dW·v. W is a quartic polynomial of the nodal values (E quadratic in ∇u, ψ quadratic in E,
    # whatever the quadrature), so D(h) = (W(u + hv) − W(u − hv))/2h = W'v + c h² exactly (the h⁴ term needs
    # W⁽⁵⁾ ≠ 0), and Richardson's (4D(h) − D(2h))/3 is W'v exactly: what is left is round-off. W sums
    # n_cells × 27 non-negative terms of ~30 operations each: within γ_m W, m = 2·27·n_cells; the
    # combination weighs the four energies by 4/(3·2h) and 1/(3·4h): ≤ 1.5 γ_m W/h. The dot f·v adds
    # Σ_i |δf_i||v_i| ≤ df‖v‖₁ and γ_N Σ|f_i v_i|. h = 1e-4 keeps the energy part at 1e-8 of dW; the bound
    # is ~3e-7 of dW, while a wrong term in f_int (its geometric part is 2e-2 of it at this ∇u) is 1e-2 off.
    h = 1e-4
    e1 = [op.energy(w) for w in pm(h)]
    e2 = [op.energy(w) for w in pm(2 * h)]
    dW = (4 * (e1[0] - e1[1]) / (2 * h) - (e2[0] - e2[1]) / (4 * h)) / 3
    f = op.internal_force(u)
    fv = f.dot(v)
    fv_abs = float(np.abs(f.getArray()) @ np.abs(v.getArray()))
    bound = (1.5 * gamma(2 * 27 * n_cells) * max(e1 + e2) / h + df * v.norm(PETSc.NormType.NORM_1)
             + gamma(model.n_dofs) * fv_abs)
    assert abs(fv - dW) <= bound, (fv, dW, bound)
    assert bound < 1e-6 * abs(dW)
    # K_T(u) v = d f_int·v: f_int is cubic in the nodal values (P = F S, F linear, S quadratic), so again the
    # central difference errs by exactly c ε² and Richardson removes it. Round-off: each f_int entry within
    # df, weighed 1.5/ε in the combination; K_T v within γ_n Σ|K_T,ij||v_j| ≤ γ_n ‖K‖∞‖v‖∞ per entry,
    # SAFETY for K_T ≠ K at this ∇u. ~2e-7 of ‖K_T v‖ (asserted below 1e-6); a tangent without its
    # geometric term is off by ~1e-2.
    eps = 1e-4
    Kv = v.duplicate()
    op.tangent(u).mult(v, Kv)
    p1, m1 = (op.internal_force(w) for w in pm(eps))
    p2, m2 = (op.internal_force(w) for w in pm(2 * eps))
    dF = p1.copy()
    dF.axpy(-1.0, m1)
    dF.scale(4 / (3 * 2 * eps))
    dF.axpy(-1 / (3 * 4 * eps), p2)
    dF.axpy(1 / (3 * 4 * eps), m2)
    dF.axpy(-1.0, Kv)
    root_n = math.sqrt(model.n_dofs)
    bound = (1.5 * df / eps + SAFETY * gamma(n_terms) * k_inf * v.norm(PETSc.NormType.INFINITY)) * root_n
    assert dF.norm() <= bound, (dF.norm(), bound, Kv.norm())
    assert bound < 1e-6 * Kv.norm()
    # K_T(0) and K are the same bilinear form in exact arithmetic (both quadratures exact on these affine
    # cells), assembled by two kernels: each entry within γ_n of its Σ|terms|, n = 27 points × 81 elasticity
    # terms × ≤ 8 cells; SAFETY for the entries' cancellation (K's rows sum to zero on rigid modes): 8e-11.
    # A tangent whose linear part differs (a factor 2 on μ, λ and μ swapped) is O(1) off.
    zero = u.duplicate()
    zero.zeroEntries()
    K0 = op.tangent(zero)
    K0.axpy(-1.0, model.K)
    assert K0.norm() < 2 * SAFETY * gamma(27 * 81 * 8) * model.K.norm()


def test_follower_tangent_is_consistent(tmp_path):
    """The Newton step with the follower load stiffness (Woodbury, rank 3) solves J du = −r for the true J.

    At the converged roll-up state for λ = 0.1 (tip turned by 0.63 rad) the load
    is raised to λ = 0.11; r = R(u) and du from solve_linearised. Central
    differences (R(u + ε du) − R(u − ε du)) / 2ε = J du = −r up to O(ε²) when
    the tangent is consistent; without the load stiffness they differ by the
    follower term's share. (Measured: defect/ε² = 14.72 from ε = 4e-2 to 2e-3.)
    """
    from mpi4py import MPI

    from reference import dolfinx_compat as dfx
    from reference.algebra.newton import NewtonSolver
    from reference.analyses.nonlinear_static import NonlinearStaticProblem
    from reference.case import load_case
    from reference.model import build_model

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

    eps = (2e-2, 5e-3)
    consistent = [defect(e) for e in eps]
    problem.consistent = False
    neglected = defect(eps[1])
    print("relative defect of J du = -r: consistent", consistent, "load stiffness neglected", neglected)
    # Theory: with the consistent tangent the defect is the central difference's C ε² (1 + O(ε²)), so the
    # two defects are in the ratio (2e-2/5e-3)² = 16; the O(ε²) correction is ~(ε|du_node|/H)² ≲ 1e-3 (a
    # node's share of du is ~1.4 cm, H = 1 cm): 1e-2. Round-off: each residual is within the floor
    # (residual_floor: 4ε‖K_T‖∞‖u‖∞) of its exact value, so a defect is within floor/(ε‖r‖) (3.5e-6 at
    # ε = 5e-3, 1 % of its defect; at ε = 1e-3 it would match the defect itself): added relative to each
    # defect. Without the load stiffness the defect is that term's share of J du, independent of ε (0.69).
    ro = [problem.residual_floor(u) / (e * r.norm()) for e in eps]
    rel = 1e-2 + ro[0] / consistent[0] + ro[1] / consistent[1]
    assert consistent[0] / consistent[1] == pytest.approx((eps[0] / eps[1]) ** 2, rel=rel), (consistent, rel)
    assert consistent[1] < 1e-3 and neglected > 0.1, (consistent, neglected)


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
    from reference.algebra.newton import NewtonFailure, NewtonSolver

    problem, start = _Arctan([0.0, 0.1, -0.2]), [3.0, -2.0, 2.5]
    with pytest.raises(NewtonFailure) as info:
        NewtonSolver(rtol=1e-12, max_iterations=25).solve(problem, _vec(start))
    assert len(info.value.history) >= 2 and "residual history" in str(info.value)
    u = _vec(start)
    res = NewtonSolver(rtol=1e-12, max_iterations=25, line_search=line_search).solve(problem, u)
    # Converged: |R| ≤ tol = 1e-12 |R₀|, and u − u* = R/R'(ξ) = R (1 + ξ²) with ξ ≈ tan c; plus the round-off
    # of arctan and tan at |u| ≤ 0.21 (a few ulps, γ₃): 2.1e-12 in all. rtol = 0: the default rtol 1e-5
    # would accept 2e-6 and hide a non-converged iterate.
    tol_u = res.tolerance * (1 + np.max(np.tan(problem.c)) ** 2) + sum_bound(3, 1.0)
    assert np.allclose(u.getArray(), np.tan(problem.c), rtol=0, atol=tol_u)
    assert res.iterations < 15 and res.residual <= res.tolerance
    # Near the root the full step is taken: quadratic convergence at the end.
    h = res.residual_history
    assert h[-1] < 1e-12 * h[0] and h[-2] < 1e-3 * h[0]


def test_newton_rejects_bad_settings():
    from core.errors import InputError
    from reference.algebra.newton import NewtonSolver

    with pytest.raises(InputError, match="max_iterations = 0"):
        NewtonSolver(max_iterations=0)
    with pytest.raises(InputError, match="line_search = 'wolfe'"):
        NewtonSolver(line_search="wolfe")
    with pytest.raises(InputError, match="rtol = 0 and atol = 0"):
        NewtonSolver(rtol=0.0, atol=0.0)
