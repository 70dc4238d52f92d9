"""Model B prestressed statics against the beam-column closed form.

Cantilever 20 × 20 mm, L = 1 m, E = 210 GPa, ν = 0 (uniform axial prestress,
no Poisson restraint at the clamp), Q2 hexahedra of 20 mm, tip loads as
uniform end tractions: axial N (tension > 0) and transverse P = 100 N.
Beam-column tip deflection, k = √(|N|/EI):

    tension:      w = P/(N k) (kL − tanh kL)
    compression:  w = P/(|N| k) (tan kL − kL)

Both → P L³/(3EI) as N → 0, with w/w_A = 1 − (2/5)(kL)² + O((kL)⁴) for tension.

Tolerance. The solid differs from Euler–Bernoulli by shear flexibility,
P L/(κGA) = 2.9e-6 m (κ = 5/6, G = E/2): 2.4e-4 of the linear deflection,
6e-4 of the stiffened one in tension (the shear part is hardly stiffened) and
1.4e-4 in compression; Q2 discretisation and end zones add ~1e-4 (the linear
solution of this mesh is 1.9e-4 above P L³/(3EI), shear included). Hence
1.5e-3 relative. Model B's own approximation — the prestress is the linear
stress of the full load, including P's bending and shear stresses — adds
nothing at first order: those stresses are odd over the section (σ_zz ∝ y)
or paired with odd kinematics (τ_yz), so they integrate out of K_geo's
bending terms.

Round-off. Every deflection here is one direct solve of K + s·K_geo, whose
tip deflection carries at most β·κ relative (tests/tolerances.py,
solve_bound), κ ≤ κ(K) = 4.4e8 (the closed form of
tests/reference/conditioning.py, computed 4.3e8 for this mesh; tension only
raises λ_min): 9.7e-5 per solve. That is far below TOL, but not below the
small differences 1 − w_B/w_A of test_small_prestress_tends_to_model_a,
whose tolerance therefore adds it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import run_nomo, run_nomo_json
from tests.reference.conditioning import bar_kappa
from tests.tolerances import solve_bound

CASE = "examples/reference/prestressed_cantilever.toml"
E, H, L, P = 210e9, 0.02, 1.0, 100.0
EI = E * H**4 / 12
W_A = P * L**3 / (3 * EI)
TOL = 1.5e-3
PER_SOLVE = solve_bound(bar_kappa(E=E, nu=0.0, length=L, width=H, height=H, size=0.02))   # module docstring


def beam_column_tip(N: float) -> float:
    """Tip deflection (m) of the cantilever with axial force N (N > 0 tension) and transverse P."""
    k = math.sqrt(abs(N) / EI)
    if N > 0:
        return P / (N * k) * (k * L - math.tanh(k * L))
    return P / (-N * k) * (math.tan(k * L) - k * L)


def _case(tmp_path, N: float, name: str = "case.toml", scale: float = 1.0):
    text = open(CASE).read().replace("force = [0.0, 100.0, 11200.0]", f"force = [0.0, {P}, {N}]")
    text = text.replace("prestress_scale = 1.0", f"prestress_scale = {scale}")
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def tension(tmp_path_factory):
    return run_nomo_json(["reference", CASE, "-o", tmp_path_factory.mktemp("ps") / "ps.h5"])


def test_tension_stiffens_as_the_beam_column(tension):
    """The example: N = 11200 N (kL = 2), w = 4.6249 mm against model A's 11.905 mm."""
    w = tension["interfaces"]["tip"]["u"][1]
    w_lin = tension["linear_interfaces"]["tip"]["u"][1]
    assert w == pytest.approx(beam_column_tip(11200.0), rel=TOL)
    assert w_lin == pytest.approx(W_A, rel=TOL)
    assert tension["negative_eigenvalues"] == 0
    assert tension["work"] < tension["linear_work"]  # stiffer: less work of the same load


def test_compression_softens_as_the_beam_column(tmp_path):
    """N = −2800 N (kL = 1, 0.41 P_cr): w/w_A = 3(tan 1 − 1) = 1.672."""
    out = run_nomo_json(["reference", _case(tmp_path, -EI / L**2), "-o", tmp_path / "c.h5"])
    assert out["interfaces"]["tip"]["u"][1] == pytest.approx(beam_column_tip(-EI / L**2), rel=TOL)


@pytest.mark.roundoff
def test_small_prestress_tends_to_model_a(tension, tmp_path):
    """w_B/w_A → 1 as the prestress → 0, linearly: 1 − ratio = (2/5)(kL)² s + O(s²) at prestress_scale s.

    The closed form at N·s gives the same ratio to O(s²); the 3D solid's
    ratio carries the shear/discretisation offset of w_A and w_B alike, which
    cancels in the ratio to ~6e-4 of (1 − ratio) (see the module docstring):
    1e-2 of (1 − ratio). The series' next term, w/w_A = 1 − (2/5)(kL)²s +
    (17/105)(kL)⁴s² − ..., is (17/42)(kL)²s = 1.6e-2 of the first at s = 1e-2,
    hence 2e-2 against the leading term.
    Both tolerances add the round-off of the two solves, 2β·κ of the ratio,
    relative to the small 1 − ratio (1.6e-2 and 1.6e-3): 1.2e-2 and 0.12 —
    the worst case; seen: ~1e-7 of the ratio. A prestress not scaled by s, or
    a K_geo with the wrong sign or factor, is off by O(1).
    """
    for s in (1e-2, 1e-3):
        out = run_nomo_json(["reference", CASE, "-o", tmp_path / f"s{s}.h5",
                             "--set", f"analysis.prestress_scale={s}"])
        ratio = out["interfaces"]["tip"]["u"][1] / out["linear_interfaces"]["tip"]["u"][1]
        expected = beam_column_tip(11200.0 * s) / W_A
        roundoff = 2 * PER_SOLVE / (1 - expected)
        assert 1 - ratio == pytest.approx(1 - expected, rel=1e-2 + roundoff), (s, ratio, expected)
        assert 1 - ratio == pytest.approx(0.4 * 4.0 * s, rel=2e-2 + roundoff)  # (kL)² = 4 at s = 1


def test_above_buckling_is_refused(tmp_path):
    """N = −2 P_cr: K + K_geo has a negative eigenvalue pair (the double Euler mode) -> NumericalError."""
    p_cr = math.pi**2 * EI / (4 * L**2)
    proc = run_nomo(["reference", _case(tmp_path, -2 * p_cr), "-o", tmp_path / "x.h5"], check=False)
    assert proc.returncode != 0 and "2 negative eigenvalue(s)" in proc.stderr and "buckling" in proc.stderr, \
        proc.stderr
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.mpi
@pytest.mark.roundoff
def test_two_ranks_match_one(tension, tmp_path):
    two = run_nomo_json(["reference", CASE, "-o", tmp_path / "two.h5"], ranks=2)
    assert two["ranks"] == 2
    a, b = np.array(tension["interfaces"]["tip"]["u"]), np.array(two["interfaces"]["tip"]["u"])
    # Two direct solves of the same matrices in two partitions: each tip component within β·κ of the exact
    # one (module docstring; the axial u_z has the far smaller rod κ, but the bending κ bounds it too):
    # 1.9e-4, against the O(1e-2) and more of a partition error. Seen: ~1e-12.
    assert abs(b[1] / a[1] - 1) < 2 * PER_SOLVE and abs(b[2] / a[2] - 1) < 2 * PER_SOLVE, (a, b)
