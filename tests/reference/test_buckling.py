"""Model B linear buckling against Euler/Engesser columns, with Dirichlet and interface supports.

Column: steel 20 × 20 mm, L = 1 m, E = 210 GPa, ν = 0, Q2 hexahedra of 20 mm
(1 × 1 × 50). With ν = 0 the prestress of an axial end traction is exactly
the uniform σ_zz = −P/A of beam theory (no Poisson restraint at a clamp),
so the 3D solid differs from the Euler column P_E = n²π²EI/(KL)² by

* shear flexibility, Engesser: P = P_E / (1 + P_E/(κGA)), κ = 5/6, G = E/2:
  −0.020 % (cantilever, mode 1), −0.18 % (mode 2), −0.079 % (pinned–pinned);
* what beam theory leaves out — the choice of shear model (Engesser vs
  Haringx differ by O(P/κGA) ~ 2e-4), end zones (O(h/L) of the shear part)
  — and Q2 discretisation of a cosine wave over 50 elements (O((h/L)⁴)):
  together below 5e-4 (measured: −4e-5 mode 1, −4e-4 mode 2, −1.7e-4
  pinned–pinned; halving the size moves mode 1 by 4e-5).

Hence the tolerance 1e-3 against the Engesser value, and the brief's 1.5 %
against Euler, which the first implies.

Round-off (tests marked ``roundoff``): a buckling factor is an eigenvalue of
G K_geo with G a factorised K⁻¹, so its relative round-off is at most
BACKWARD·‖K‖/(φᵀKφ/φᵀφ) ≤ BACKWARD·κ(K) (tolerances.eig_bound; the Rayleigh
quotient of K at a bending mode is ≥ λ_min(K)), κ(K) = 4.3e8 computed for
this column (closed form 4.4e8, tests/reference/conditioning.py): 9.5e-5. The
eigensolver stops at a 2-norm residual tol = 1e-10 relative to |μ|; G K_geo
is self-adjoint in the K inner product, so the factor is then within
‖r‖_K/‖φ‖_K ≤ √κ(K)·tol = 2e-6 of an exact one (the residual bound of a
self-adjoint operator, in that inner product). Their sum, per factor, bounds what two computations of the
same factor may differ by; it stays 5× below the 1e-3 physics band and far
below the O(1) of a partition, sign or linearity error.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI

from reference.analyses.buckling import DEFAULTS
from reference.case import load_case
from reference.model import build_model
from reference.results import read_results
from tests.conftest import run_nomo, run_nomo_json
from tests.reference.conditioning import computed_extremes
from tests.tolerances import SAFETY, eig_bound, sum_bound

CASE = "examples/reference/euler_buckling.toml"
E, H, L = 210e9, 0.02, 1.0
I, A = H**4 / 12, H**2
KGA = 5 / 6 * (E / 2) * A  # ν = 0


def euler(n_half_waves: float, K: float) -> float:
    """n-th Euler load of a column with effective-length factor K (mode n: n_half_waves scaling)."""
    return (n_half_waves * math.pi) ** 2 * E * I / (K * L) ** 2


def engesser(p_euler: float) -> float:
    return p_euler / (1 + p_euler / KGA)


def test_reference_value_matches_the_case_file():
    # P_cr = π²EI/(4L²) as quoted (5 digits) in examples/reference/euler_buckling.toml: half a unit of its last digit.
    assert euler(1, 2.0) == pytest.approx(6908.7, abs=0.05)


@pytest.fixture(scope="module")
def factor_roundoff():
    """Relative round-off of one computed buckling factor of the column (module docstring): ~9.7e-5."""
    lam_max, lam_min = computed_extremes(build_model(load_case(CASE), MPI.COMM_WORLD).K)
    return eig_bound(lam_max, lam_min) + math.sqrt(lam_max / lam_min) * DEFAULTS["tol"]


@pytest.fixture(scope="module")
def cantilever(tmp_path_factory):
    out = tmp_path_factory.mktemp("euler") / "euler.h5"
    return run_nomo_json(["reference", CASE, "-o", out])


@pytest.mark.roundoff
def test_cantilever_column_matches_euler(cantilever, factor_roundoff):
    lam = np.array(cantilever["buckling_factors"])
    assert lam.shape == (4,)
    p1, p2 = euler(1, 2.0), euler(3, 2.0)  # cantilever modes: (2n − 1)π/(2L) waves -> 1, 9 × P_E
    assert np.all(np.abs(lam[:2] / p1 - 1) < 0.015), lam
    assert np.all(np.abs(lam[:2] / engesser(p1) - 1) < 1e-3), (lam[:2], engesser(p1))
    assert np.all(np.abs(lam[2:] / engesser(p2) - 1) < 1e-3), (lam[2:], engesser(p2))
    # Square section on a 1 × 1 × 50 mesh: each factor is a double one in exact arithmetic, split only by
    # round-off, at most that of the two factors (module docstring; seen: 6.5e-9 and 1.0e-9, i.e.
    # 0.07 ε·κ). A section or mesh that were not symmetric under x ↔ y splits them by O(1e-2).
    assert lam[1] / lam[0] - 1 < 2 * factor_roundoff and lam[3] / lam[2] - 1 < 2 * factor_roundoff
    # Solver tolerance, not round-off: Krylov–Schur accepts a pair when its residual estimate is below
    # tol = 1e-10; the explicit residual applies the same factorised operator once more, so it differs
    # from the estimate only by that application's rounding (the solve's forward error is the same in
    # every application: it moves the pair, not its residual). 10·tol; the library refuses 1e3·tol.
    assert max(cantilever["mode_residuals"]) < 10 * DEFAULTS["tol"]
    assert cantilever["sturm_check"] is True and cantilever["factors_in_range"] >= 4


@pytest.mark.mpi
@pytest.mark.roundoff
def test_two_ranks_give_the_serial_factors(cantilever, factor_roundoff, tmp_path):
    two = run_nomo_json(["reference", CASE, "-o", tmp_path / "two.h5"], ranks=2)
    assert two["ranks"] == 2 and two["n_dofs"] == cantilever["n_dofs"]
    a, b = np.array(cantilever["buckling_factors"]), np.array(two["buckling_factors"])
    # Same discrete problem in two partitions (the same K up to a permutation): each factor is within
    # the round-off of the module docstring of the exact one, so they agree to twice that (1.9e-4).
    assert np.max(np.abs(b / a - 1)) < 2 * factor_roundoff, b / a - 1


PINNED = """
[mesh]
builder = "bar"
params = { length = 1.0, width = 0.02, height = 0.02 }
size = 0.02
hex = true
[materials]
steel = "E=210e9,nu=0,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
[[supports]]
interface = "root"
components = ["ux", "uy", "uz", "rz"]
[[supports]]
interface = "tip"
components = ["ux", "uy"]
[[loads]]
interface = "tip"
force = [0.0, 0.0, -1.0]
[analysis]
type = "buckling"
write_modes = true
modes_file = "modes.xdmf"
"""


@pytest.mark.roundoff
def test_pinned_column_on_interface_supports(tmp_path):
    """Bᵀu constraints only (ends free to warp, fits pinned): the eigenproblem restricted to ker Cᵀ.

    The supports are statically determinate, so the reaction is B's uniform
    traction too and the prestress uniform: Euler K = 1 applies.
    """
    case = tmp_path / "pinned.toml"
    case.write_text(PINNED)
    out = run_nomo_json(["reference", case, "-o", tmp_path / "pinned.h5"])
    lam = np.array(out["buckling_factors"])
    assert np.all(np.abs(lam[:2] / engesser(euler(1, 1.0)) - 1) < 1e-3), lam
    # max |Cᵀφ|/‖φ‖: G's Schur step puts every Krylov vector in ker Cᵀ to the rounding of patch sums (no
    # κ: the correction uses the same computed solve), Σ_i |c_i||φ_i| ≤ ‖c‖₁ max|φ| over the 27 DOFs of a
    # 3 × 3-node end patch, max|φ| = 1 (scaled so). ‖c‖₁ = 1 for a translation row (the patch mean) and
    # ≤ (b/√2)·A/J_zz = 6/(√2 b) = 212 m⁻¹ for rz (J_zz = b⁴/6). SAFETY for the Krylov combinations:
    # bound 1.3e-11; a G without the Schur step leaves the penalty's ~1e-7.
    assert out["constraint_violation"] <= SAFETY * sum_bound(27, 6 / (math.sqrt(2) * H))
    assert out["sturm_check"] is True
    assert (tmp_path / "modes.xdmf").is_file() and out["modes_file"] == str(tmp_path / "modes.xdmf")
    # Mode 1 = sin(πz/L) scaled to a largest component of 1: the end fits stay put and rotate by
    # π/L about the axis normal to the deflection (shear changes that by ~2e-4; 1 % for the mesh).
    res = read_results(str(tmp_path / "pinned.h5"))
    tip = res["extra"]["mode_motion_tip"][0]
    # The tip's held ux, uy: the same patch sums with ‖c‖₁ = 1 (see constraint_violation above): 1.3e-13 m.
    assert np.max(np.abs(tip[:2])) <= SAFETY * sum_bound(27, 1.0)
    assert np.max(np.abs(tip[3:5])) == pytest.approx(math.pi / L, rel=0.01)


@pytest.mark.roundoff
def test_tension_has_no_positive_factor_and_reverse_gives_compression(cantilever, factor_roundoff, tmp_path):
    """K_geo is linear in σ₀: the reversed (tension) load has factors −λ of the compression ones."""
    out = run_nomo_json(["reference", CASE, "-o", tmp_path / "t.h5", "--set", "analysis.reverse=true",
                         "--set", 'loads=[{interface = "tip", force = [0.0, 0.0, 1.0]}]'])
    assert out["buckling_factors"] == [] and "note" in out
    rev = np.array(out["reverse_buckling_factors"])
    # Exact in exact arithmetic (K_geo(−σ₀) = −K_geo(σ₀)); two eigensolves, each within the module
    # docstring's round-off: 2 × 9.7e-5. A K_geo not linear in σ₀ or a sign slip is O(1).
    assert np.max(np.abs(-rev / np.array(cantilever["buckling_factors"]) - 1)) < 2 * factor_roundoff, rev


def test_bad_mode_count_is_named(tmp_path):
    proc = run_nomo(["reference", CASE, "-o", tmp_path / "x.h5", "--set", "analysis.n=0"], check=False)
    assert proc.returncode != 0 and "n = 0" in proc.stderr and "whole number" in proc.stderr, proc.stderr
