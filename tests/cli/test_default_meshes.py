"""`nomo mesh` + `nomo info` on every default body: tags present, masses against closed forms."""
from __future__ import annotations

import pytest

from meshes import registry
from reference.materials import LIBRARY
from tests.conftest import run_nomo, run_nomo_json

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


def test_panel_mass_matches_the_nominal_areal_mass(default_meshes):
    """3 kg/m^2 of sandwich plus the aluminium brackets and flanges (closed form from the dimensions).

    The mesh's volumes are exact for straight-sided cells, so the total agrees
    to round-off; the issue asks for 1 %: the areal mass of the plate alone is
    checked at that tolerance, the total at 1e-9.
    """
    from meshes import panel

    info = run_nomo_json(["info", default_meshes["panel"]])
    dims = panel.DEFAULTS
    area = dims["length"] * dims["width"]
    sandwich = info["volumes"]["panel_sandwich"]["mass_kg"]
    assert sandwich / area == pytest.approx(3.0, rel=0.01)
    nominal = panel.nominal_mass({m: LIBRARY[m].rho for m in ("panel_sandwich", "aluminium")})
    assert info["mass_kg"] == pytest.approx(nominal["total"], rel=1e-9)
    assert info["volumes"]["aluminium"]["mass_kg"] == pytest.approx(nominal["aluminium"], rel=1e-9)


def test_panel_hex_and_tet_meshes_agree(tmp_path):
    """Two discretisations (Q2 hexahedra, the default; P2 tetrahedra) of the free-free panel.

    They converge to the same frequencies from above; at the default sizes the
    measured gap is 0.2 % (notes/performance.md: P2 tets one element through a
    thin panel are within 0.16 % of a fine model), so 1 % is a safe bound.
    """
    hexa, tet = tmp_path / "hex.msh", tmp_path / "tet.msh"
    run_nomo(["mesh", "panel", "-o", hexa])
    run_nomo(["mesh", "panel", "--tet", "-o", tet])
    fh = run_nomo_json(["modes", hexa, "--n", "6"])
    ft = run_nomo_json(["modes", tet, "--n", "6"])
    assert fh["rigid_modes"] == ft["rigid_modes"] == 6
    for a, b in zip(fh["frequencies_hz"], ft["frequencies_hz"]):
        assert a == pytest.approx(b, rel=0.01)
