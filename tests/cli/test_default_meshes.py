"""`nomo mesh` + `nomo info` on every default body: tags present, masses against closed forms."""
from __future__ import annotations

import pytest

from meshes import registry
from reference.materials import LIBRARY
from tests.conftest import run_nomo, run_nomo_json
from tests.tolerances import gamma

DEFAULT_BODIES = ("panel", "yoke", "antiroll_bar", "bar", "plate")


@pytest.fixture(scope="module")
def default_meshes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("defaults")
    paths = {}
    for name in DEFAULT_BODIES:
        paths[name] = folder / f"{name}.msh"
        run_nomo(["mesh", name, "-o", paths[name]])
    return paths


@pytest.mark.parametrize("name", DEFAULT_BODIES)
def test_info_prints_every_interface_tag(default_meshes, name):
    text = run_nomo(["info", default_meshes[name]]).stdout
    for patch in registry.spec(name).interfaces:
        assert f"  {patch} " in text, f"{name}: interface '{patch}' missing from nomo info:\n{text}"
    info = run_nomo_json(["info", default_meshes[name]])
    assert set(registry.spec(name).interfaces) <= set(info["surfaces"])
    assert info["quality"]["worst"] > 1e-3 and info["dofs"]["vector_degree_2"] > info["dofs"]["vector_degree_1"]


@pytest.mark.roundoff
def test_panel_mass_matches_the_nominal_areal_mass(default_meshes):
    """3 kg/m^2 of sandwich plus the aluminium brackets and flanges (closed form from the dimensions).

    The mesh's volumes are exact for straight-sided cells, so the total agrees
    to round-off; the issue asks for 1 %: the areal mass of the plate alone is
    checked at that tolerance, the masses at their round-off bound.

    nomo info integrates ρ dV with DOLFINx at the form's estimated degree, 6 on
    the Q2 hexahedra (4^3 = 64 points per cell, as many as gmsh's Gauss6), over
    the cells of the file. Its round-off is therefore bounded by what
    tests/meshes/roundoff.measure_bound finds for gmsh's integral over the same
    cells (γ_n over the terms, each cell's det J with its cancellation X/h),
    plus basix's own rule (weights computed to a few ε: γ_64). The closed form
    is 4 roundings (γ_4), the products with ρ and the sum of the two materials
    γ_2. About 2e-11 in all; a bracket missing is 4 % of the aluminium.
    """
    import gmsh

    from meshes import panel
    from meshes.session import gmsh_session
    from tests.meshes.roundoff import measure_bound

    info = run_nomo_json(["info", default_meshes["panel"]])
    dims = panel.DEFAULTS
    area = dims["length"] * dims["width"]
    sandwich = info["volumes"]["panel_sandwich"]["mass_kg"]
    assert sandwich / area == pytest.approx(3.0, rel=0.01)
    rho = {m: LIBRARY[m].rho for m in ("panel_sandwich", "aluminium")}
    nominal = panel.nominal_mass(rho)
    with gmsh_session(verbosity=0):
        gmsh.open(str(default_meshes["panel"]))
        bound = {m: rho[m] * measure_bound(3, m).measure + (gamma(64) + gamma(4) + gamma(2)) * nominal[m] for m in rho}
    assert info["mass_kg"] == pytest.approx(nominal["total"], abs=sum(bound.values()) + gamma(2) * nominal["total"])
    assert info["volumes"]["aluminium"]["mass_kg"] == pytest.approx(nominal["aluminium"], abs=bound["aluminium"])


def test_panel_hex_and_tet_meshes_agree(tmp_path):
    """Two discretisations (Q2 hexahedra, the default; P2 tetrahedra) of the free-free panel.

    Both are conforming, so their frequencies converge to the same values from
    above (Rayleigh–Ritz) and differ by at most the larger discretisation error.
    That is the tetrahedra's: P2 tetrahedra one element through a thin panel
    came out within 0.16 % of a fine model's frequencies in the performance
    study of the default sizes, and the gap measured here is 0.2 %; 1 % (the
    issue's accuracy target) is therefore a safe bound. It is a discretisation
    bound taken from that study, not derived in closed form here.
    """
    hexa, tet = tmp_path / "hex.msh", tmp_path / "tet.msh"
    run_nomo(["mesh", "panel", "-o", hexa])
    run_nomo(["mesh", "panel", "--tet", "-o", tet])
    fh = run_nomo_json(["modes", hexa, "--n", "6"])
    ft = run_nomo_json(["modes", tet, "--n", "6"])
    assert fh["rigid_modes"] == ft["rigid_modes"] == 6
    for a, b in zip(fh["frequencies_hz"], ft["frequencies_hz"]):
        assert a == pytest.approx(b, rel=0.01)
