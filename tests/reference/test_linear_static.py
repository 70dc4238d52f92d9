"""Model A against Timoshenko beam theory, with Dirichlet and with interface (Bᵀu) supports."""
from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import run_nomo_json

CASE = "examples/reference/cantilever_static.toml"
E, NU0, H, L, P = 210e9, 0.0, 0.02, 1.0, 100.0
I, A = H**4 / 12, H**2
KAPPA = 5 / 6  # shear correction factor of a square section (Timoshenko)


def timoshenko_tip(nu: float) -> tuple[float, float]:
    G = E / (2 * (1 + nu))
    return P * L**3 / (3 * E * I) + P * L / (KAPPA * G * A), P * L**2 / (2 * E * I)


@pytest.mark.parametrize("kind", ["dirichlet", "interface"])
def test_cantilever_tip_matches_timoshenko(kind, tmp_path):
    """nu = 0 so the clamped face adds no Poisson stiffening; Q2 hexahedra at h/2 across the section.

    With nu = 0 the 3D solution differs from Timoshenko only by the end zones
    (warping restraint at the clamp, load spreading at the tip), O(h/L) = 2 %
    of the shear part, i.e. ~1e-5 of the total: 0.2 % covers discretisation.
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
    assert np.max(np.abs(root["u"] + root["rot"])) < 1e-12  # held exactly either way
    assert out["n_dofs"] > 0 and out["ranks"] == 1


@pytest.mark.mpi
def test_two_ranks_match_one(tmp_path):
    one = run_nomo_json(["reference", CASE, "-o", tmp_path / "a.h5"])
    two = run_nomo_json(["reference", CASE, "-o", tmp_path / "b.h5"], ranks=2)
    a, b = np.array(one["interfaces"]["tip"]["u"]), np.array(two["interfaces"]["tip"]["u"])
    assert two["ranks"] == 2
    assert abs(b[1] / a[1] - 1) < 1e-9


def test_mechanism_is_rejected_before_assembly(tmp_path):
    from tests.conftest import run_nomo

    case = tmp_path / "case.toml"
    text = open(CASE).read().replace('kind = "dirichlet"', 'kind = "interface"\ncomponents = ["ux", "uy", "uz"]')
    case.write_text(text)
    proc = run_nomo(["reference", case, "-o", tmp_path / "x.h5"], check=False)
    assert proc.returncode == 2 and "mechanism" in proc.stderr and "rotation" in proc.stderr, proc.stderr
    assert not (tmp_path / "x.h5").exists()
