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
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from reference.results import read_results
from tests.conftest import run_nomo, run_nomo_json

CASE = "examples/reference/euler_buckling.toml"
E, H, L = 210e9, 0.02, 1.0
I, A = H**4 / 12, H**2
KGA = 5 / 6 * (E / 2) * A  # ν = 0


def euler(n_half_waves: float, K: float) -> float:
    """n-th Euler load of a column with effective-length factor K (mode n: n_half_waves scaling)."""
    return (n_half_waves * math.pi) ** 2 * E * I / (K * L) ** 2


def engesser(p_euler: float) -> float:
    return p_euler / (1 + p_euler / KGA)


def test_reference_value_matches_the_notes():
    assert euler(1, 2.0) == pytest.approx(6908.7, abs=0.05)


@pytest.fixture(scope="module")
def cantilever(tmp_path_factory):
    out = tmp_path_factory.mktemp("euler") / "euler.h5"
    return run_nomo_json(["reference", CASE, "-o", out])


def test_cantilever_column_matches_euler(cantilever):
    lam = np.array(cantilever["buckling_factors"])
    assert lam.shape == (4,)
    p1, p2 = euler(1, 2.0), euler(3, 2.0)  # cantilever modes: (2n − 1)π/(2L) waves -> 1, 9 × P_E
    assert np.all(np.abs(lam[:2] / p1 - 1) < 0.015), lam
    assert np.all(np.abs(lam[:2] / engesser(p1) - 1) < 1e-3), (lam[:2], engesser(p1))
    assert np.all(np.abs(lam[2:] / engesser(p2) - 1) < 1e-3), (lam[2:], engesser(p2))
    # Square section: each factor is a double one, split only by the mesh's rounding.
    assert lam[1] / lam[0] - 1 < 1e-6 and lam[3] / lam[2] - 1 < 1e-6
    assert max(cantilever["mode_residuals"]) < 1e-9
    assert cantilever["sturm_check"] is True and cantilever["factors_in_range"] >= 4


@pytest.mark.mpi
def test_two_ranks_give_the_serial_factors(cantilever, tmp_path):
    two = run_nomo_json(["reference", CASE, "-o", tmp_path / "two.h5"], ranks=2)
    assert two["ranks"] == 2 and two["n_dofs"] == cantilever["n_dofs"]
    a, b = np.array(cantilever["buckling_factors"]), np.array(two["buckling_factors"])
    # Same discrete problem; eigen tolerance 1e-10 on the residual -> factors agree far below 1e-8.
    assert np.max(np.abs(b / a - 1)) < 1e-8, b / a - 1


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
    assert out["constraint_violation"] < 1e-12 and out["sturm_check"] is True
    assert (tmp_path / "modes.xdmf").is_file() and out["modes_file"] == str(tmp_path / "modes.xdmf")
    # Mode 1 = sin(πz/L) scaled to a largest component of 1: the end fits stay put and rotate by
    # π/L about the axis normal to the deflection (shear changes that by ~2e-4; 1 % for the mesh).
    res = read_results(str(tmp_path / "pinned.h5"))
    tip = res["extra"]["mode_motion_tip"][0]
    assert np.max(np.abs(tip[:2])) < 1e-10
    assert np.max(np.abs(tip[3:5])) == pytest.approx(math.pi / L, rel=0.01)


def test_tension_has_no_positive_factor_and_reverse_gives_compression(cantilever, tmp_path):
    """K_geo is linear in σ₀: the reversed (tension) load has factors −λ of the compression ones."""
    out = run_nomo_json(["reference", CASE, "-o", tmp_path / "t.h5", "--set", "analysis.reverse=true",
                         "--set", 'loads=[{interface = "tip", force = [0.0, 0.0, 1.0]}]'])
    assert out["buckling_factors"] == [] and "note" in out
    rev = np.array(out["reverse_buckling_factors"])
    assert np.max(np.abs(-rev / np.array(cantilever["buckling_factors"]) - 1)) < 1e-8, rev


def test_bad_mode_count_is_named(tmp_path):
    proc = run_nomo(["reference", CASE, "-o", tmp_path / "x.h5", "--set", "analysis.n=0"], check=False)
    assert proc.returncode != 0 and "n = 0" in proc.stderr and "whole number" in proc.stderr, proc.stderr
