"""Model A against Timoshenko beam theory, with Dirichlet and with interface (Bᵀu) supports.

Round-off bounds (tests marked ``roundoff``) come from tests/tolerances.py; the
condition number of the example's K is the closed form of
tests/reference/conditioning.py, κ = 1.6e9 for this mesh (2 × 2 × 100 Q2
cubes of 10 mm, ν = 0.3, clamped; computed 1.5e9), hence no SAFETY factor.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import run_nomo_json
from tests.reference.conditioning import bar_kappa
from tests.tolerances import SAFETY, solve_bound, sum_bound

CASE = "examples/reference/cantilever_static.toml"
E, NU0, H, L, P = 210e9, 0.0, 0.02, 1.0, 100.0
I, A = H**4 / 12, H**2
KAPPA = 5 / 6  # shear correction factor of a square section (Timoshenko)


def timoshenko_tip(nu: float) -> tuple[float, float]:
    G = E / (2 * (1 + nu))
    return P * L**3 / (3 * E * I) + P * L / (KAPPA * G * A), P * L**2 / (2 * E * I)


@pytest.mark.roundoff
@pytest.mark.parametrize("kind", ["dirichlet", "interface"])
def test_cantilever_tip_matches_timoshenko(kind, tmp_path):
    """nu = 0 so the clamped face adds no Poisson stiffening; Q2 hexahedra at h/2 across the section.

    With nu = 0 the 3D solution differs from Timoshenko only by the end zones
    (warping restraint at the clamp, load spreading at the tip), O(h/L) = 2 %
    of the shear part, i.e. ~1e-5 of the total. The tip deflection is the
    compliance, whose Q2 error is that of the strain energy, O((h/L)⁴) for the
    cubic beam field over 100 cells along L (the section's linear stress is in
    the space): far below 1e-5. 0.2 % is the brief's accuracy for model A,
    two orders above both.
    """
    case = tmp_path / "case.toml"
    text = open(CASE).read().replace('kind = "dirichlet"', f'kind = "{kind}"')
    text = text.replace('steel = "E=210e9,nu=0.3,rho=7850"', 'steel = "E=210e9,nu=0,rho=7850"')
    case.write_text(text)
    out = run_nomo_json(["reference", case, "-o", tmp_path / "out.h5"])
    w_ref, th_ref = timoshenko_tip(NU0)
    tip = out["interfaces"]["tip"]
    assert tip["u"][1] == pytest.approx(w_ref, rel=2e-3)
    assert -tip["rot"][0] == pytest.approx(th_ref, rel=2e-3)
    root = out["interfaces"]["root"]
    # Held exactly either way. Dirichlet: the patch's nodes are 0, so is its fit (bitwise). Interface: the
    # Schur step leaves Cᵀu at the rounding of sums over the patch's 75 DOFs (5 × 5 nodes), no κ (the
    # correction uses the same computed solve), Σ_i |c_i||u_i| ≤ ‖c‖₁ max|u|, max|u| ≤ |w_tip|, with
    # ‖c‖₁ = 1 for a translation (the patch mean) and ≤ (H/2)·A/J_xx = 6/H m⁻¹ for a rotation. SAFETY
    # for the terms of the penalised solve and its correction. ~2e-15 m and 6e-13 rad, against the
    # penalty's O(1e-7)·|w_tip| without the Schur step.
    w_tip = abs(tip["u"][1])
    assert np.max(np.abs(root["u"])) <= SAFETY * sum_bound(75, w_tip)
    assert np.max(np.abs(root["rot"])) <= SAFETY * sum_bound(75, 6 / H * w_tip)
    assert out["n_dofs"] > 0 and out["ranks"] == 1


@pytest.mark.mpi
@pytest.mark.roundoff
def test_two_ranks_match_one(tmp_path):
    one = run_nomo_json(["reference", CASE, "-o", tmp_path / "a.h5"])
    two = run_nomo_json(["reference", CASE, "-o", tmp_path / "b.h5"], ranks=2)
    a, b = np.array(one["interfaces"]["tip"]["u"]), np.array(two["interfaces"]["tip"]["u"])
    assert two["ranks"] == 2
    # The tip deflection ℓᵀu of a solve (K + δK)û = f, ‖δK‖ ≤ β‖K‖, is off by wᵀδKû (w = K⁻¹ℓ ∝ u here,
    # ℓ being the tip load's own patch): relative β‖K‖‖u‖²/uᵀKu ≤ β·κ — the static bending shape is
    # nearly the first mode, so no less. Two partitions, two solves: 2β·κ = 7e-4 (module docstring;
    # seen 2e-10). A partition error (a ghost contribution or patch load lost) is O(1e-2) or more.
    kappa = bar_kappa(E=E, nu=0.3, length=L, width=H, height=H, size=0.01)
    assert abs(b[1] / a[1] - 1) < 2 * solve_bound(kappa), b / a - 1


def test_mechanism_is_rejected_before_assembly(tmp_path):
    from tests.conftest import run_nomo

    case = tmp_path / "case.toml"
    text = open(CASE).read().replace('kind = "dirichlet"', 'kind = "interface"\ncomponents = ["ux", "uy", "uz"]')
    case.write_text(text)
    proc = run_nomo(["reference", case, "-o", tmp_path / "x.h5"], check=False)
    assert proc.returncode == 2 and "mechanism" in proc.stderr and "rotation" in proc.stderr, proc.stderr
    assert not (tmp_path / "x.h5").exists()
