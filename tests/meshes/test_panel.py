"""The solar-array panel: checks, closed-form masses, patches at their places, element kinds."""
from __future__ import annotations

import gmsh
import numpy as np
import pytest

from meshes import registry
from meshes.checks import check_model, group_centroid, group_measure
from meshes.errors import InputError
from meshes.options import MeshOptions
from meshes.panel import (
    DEFAULT_OPTIONS,
    DEFAULTS,
    INTERFACES,
    build_panel,
    interface_patches,
    nominal_mass,
    nominal_volumes,
)
from reference.materials import LIBRARY

MATERIALS = ("panel_sandwich", "aluminium")
RHO = {m: LIBRARY[m].rho for m in MATERIALS}
COARSE = 0.3  # m: a few hundred cells, well under a second per mesh
VARIANTS = [
    pytest.param(MeshOptions(hex=True, order=1, size=COARSE), id="hex-q1"),
    pytest.param(MeshOptions(hex=True, order=2, size=COARSE), id="hex-q2"),
    pytest.param(MeshOptions(hex=False, order=1, size=COARSE), id="tet-p1"),
    pytest.param(MeshOptions(hex=False, order=2, size=COARSE), id="tet-p2"),
]
# Flat faces: element volumes add up to the geometry's exactly, up to rounding
# and gmsh's tabulated Gauss weights (measured 3.4e-12 relative for
# tetrahedra, 1e-15 for hexahedra), so 1e-9 is far below any geometric error
# (a missing bracket would be 2.7e-2 of the aluminium) and above the noise.
RTOL = 1e-9


def check():
    return check_model(required_volumes=MATERIALS, required_surfaces=INTERFACES)


@pytest.mark.parametrize("options", VARIANTS)
def test_variants_pass_the_mesh_checks(session, options):
    build_panel(options)
    report = check()
    assert report.cell_type == ("hexahedron" if options.hex else "tetrahedron")
    assert report.order == options.order
    assert set(report.surfaces) == set(INTERFACES)


def test_default_mesh_is_q2_hexahedra_and_passes_the_checks(session, q):
    assert registry.default_options("panel") == DEFAULT_OPTIONS
    assert DEFAULT_OPTIONS.hex and DEFAULT_OPTIONS.order == 2 and DEFAULT_OPTIONS.layers == 2
    build_panel(DEFAULT_OPTIONS)
    report = check()
    assert q.cell_type_names() == {"Hexahedron 27"}  # only hexahedra: no prism or wedge left
    assert report.worst_quality > 0.99  # rectangular boxes: scaled Jacobian 1


@pytest.mark.parametrize("hexa, low, high", [(True, 20e3, 40e3), (False, 20e3, 40e3)], ids=["hex", "tet"])
def test_default_size_gives_the_documented_dof_range(session, hexa, low, high):
    # the default sizes were chosen for 20-40k vector P2/Q2 DOFs (3 x nodes of the order-2 mesh)
    build_panel(DEFAULT_OPTIONS.with_(hex=hexa))
    dofs = 3 * check().n_nodes
    assert low <= dofs <= high, dofs


@pytest.mark.parametrize("layers", [1, 2, 3])
def test_layers_through_the_thickness(session, layers):
    build_panel(MeshOptions(hex=True, order=2, size=COARSE, layers=layers))
    _, xyz, _ = gmsh.model.mesh.getNodes()
    z = np.asarray(xyz).reshape(-1, 3)[:, 2]
    levels = np.unique(np.round(z[z <= DEFAULTS["thickness"] + 1e-9], 9))
    assert len(levels) == 2 * layers + 1  # order 2: corner and mid-edge node levels


@pytest.mark.parametrize("options", [VARIANTS[1], VARIANTS[3]])
def test_mass_equals_the_closed_form(session, options):
    build_panel(options)
    volumes = nominal_volumes()
    for name in MATERIALS:
        assert group_measure(3, name) == pytest.approx(volumes[name], rel=RTOL), name
    mass = {name: group_measure(3, name) * RHO[name] for name in MATERIALS}
    expected = nominal_mass(RHO)
    assert sum(mass.values()) == pytest.approx(expected["total"], rel=RTOL)
    # the sandwich is the 3 kg/m^2 of DESIGN.md; total = 3 kg/m^2 * area + appendages
    area = DEFAULTS["length"] * DEFAULTS["width"]
    appendages = expected["aluminium"]
    assert sum(mass.values()) == pytest.approx(3.0 * area + appendages, rel=0.01)
    assert mass["panel_sandwich"] / area == pytest.approx(3.0, rel=0.01)


@pytest.mark.parametrize("options", [VARIANTS[0], VARIANTS[3]])
def test_interface_patches_have_their_closed_form_areas_and_centroids(session, options):
    build_panel(options)
    patches = interface_patches()
    assert set(patches) == set(INTERFACES)
    for name, patch in patches.items():
        assert group_measure(2, name) == pytest.approx(patch.area, rel=RTOL), name
        # flat patches: the centroid is exact up to rounding (coordinates ~1 m)
        np.testing.assert_allclose(group_centroid(2, name), patch.centroid, atol=1e-9, err_msg=name)


def test_centre_marker_is_a_small_square_at_the_panel_centre(session):
    build_panel(MeshOptions(hex=True, size=COARSE))
    L, W, t = DEFAULTS["length"], DEFAULTS["width"], DEFAULTS["thickness"]
    np.testing.assert_allclose(group_centroid(2, "centre"), [L / 2, W / 2, t], atol=1e-9)
    assert group_measure(2, "centre") == pytest.approx(DEFAULTS["marker_size"] ** 2, rel=RTOL)
    # a patch of its own in the top face: every node of it on z = t within the square
    ptag = dict((gmsh.model.getPhysicalName(2, p), p) for _, p in gmsh.model.getPhysicalGroups(2))["centre"]
    nodes, _ = gmsh.model.mesh.getNodesForPhysicalGroup(2, ptag)
    xyz = np.array([gmsh.model.mesh.getNode(n)[0] for n in nodes])
    half = DEFAULTS["marker_size"] / 2 + 1e-12
    assert np.allclose(xyz[:, 2], t) and np.all(np.abs(xyz[:, 0] - L / 2) <= half)
    assert np.all(np.abs(xyz[:, 1] - W / 2) <= half)


def test_brackets_sit_at_their_hinge_positions():
    L, W = DEFAULTS["length"], DEFAULTS["width"]
    p = interface_patches(bracket_x=0.5)
    np.testing.assert_allclose([p["hinge_y0_a"].centroid[0], p["hinge_y0_b"].centroid[0]], [L / 2 - 0.5, L / 2 + 0.5])
    assert p["hinge_y0_a"].centroid[1] < 0 < W < p["hinge_y1_a"].centroid[1]  # outside the hinge edges
    assert p["hinge_y0_a"].normal == (0.0, -1.0, 0.0) and p["hinge_y1_b"].normal == (0.0, 1.0, 0.0)


@pytest.mark.parametrize("hexa", [True, False], ids=["hex", "tet"])
def test_other_dimensions_mesh_and_keep_the_closed_form(session, hexa):
    # the flange edges cut through the marker's columns and the brackets move
    dims = {"flange_x": 0.04, "bracket_x": 0.9, "thickness": 0.03, "flange_height": 0.03, "marker_size": 0.08}
    build_panel(MeshOptions(hex=hexa, size=COARSE), **dims)
    check()
    volumes = nominal_volumes(**dims)
    for name in MATERIALS:
        assert group_measure(3, name) == pytest.approx(volumes[name], rel=RTOL), name
    for name, patch in interface_patches(**dims).items():
        assert group_measure(2, name) == pytest.approx(patch.area, rel=RTOL), name


def test_nominal_mass_of_the_default_panel():
    m = nominal_mass(RHO)
    assert m["panel_sandwich"] == pytest.approx(2.2 * 1.6 * 0.025 * 120.0, rel=1e-12)
    # 4 brackets 0.08 x 0.06 x 0.025 m and 2 flanges 0.12 x 0.005 x 0.05 m of aluminium
    assert m["aluminium"] == pytest.approx((4 * 0.08 * 0.06 * 0.025 + 2 * 0.12 * 0.005 * 0.05) * 2700.0, rel=1e-12)
    assert m["total"] == pytest.approx(m["panel_sandwich"] + m["aluminium"], rel=1e-15)


@pytest.mark.parametrize(
    "dims, match",
    [
        ({"lenght": 2.0}, r"unknown dimension\(s\) lenght \(known: length, width"),
        ({"thickness": -0.01}, r"`thickness` = -0.01: must be a positive length in m \(default 0.025\)"),
        ({"bracket_x": 1.09}, r"stick out past the panel's ends.*make `bracket_x` smaller than 1.06"),
        ({"bracket_x": 0.03}, r"brackets of an edge overlap.*at least 0.04"),
        ({"flange_inset": 0.002}, r"over the hinge edge; make it larger than 0.0025"),
        ({"flange_length": 2.5}, r"outside the plate \[0, 2.2\]"),
        ({"marker_size": 2.0}, r"centre marker.*does not fit"),
    ],
)
def test_bad_dimensions_name_the_input_and_the_fix(dims, match):
    with pytest.raises(InputError, match=match):
        nominal_volumes(**dims)


def test_nominal_mass_needs_every_density():
    with pytest.raises(InputError, match=r"`densities` lacks aluminium"):
        nominal_mass({"panel_sandwich": 120.0})


def test_registry_builds_and_writes_the_panel(tmp_path):
    report = registry.write_mesh("panel", MeshOptions(hex=True, size=COARSE), {"width": 1.5}, tmp_path / "p.msh")
    assert (tmp_path / "p.msh").is_file() and report.cell_type == "hexahedron"
    assert set(report.volumes) == set(MATERIALS)


def test_structured_layout_refuses_t_junctions(session):
    # the hex layout relies on transfinite_layout: a surface with a T-junction
    # (five curves) cannot be meshed structured and must be refused, not meshed badly
    from meshes.errors import MeshError
    from meshes.gmsh_tools import transfinite_layout

    occ = gmsh.model.occ
    cells = [occ.addRectangle(0, 0, 0, 1, 1), occ.addRectangle(1, 0, 0, 1, 1), occ.addRectangle(0, 1, 0, 2, 1)]
    out, _ = occ.fragment([(2, c) for c in cells], [])
    occ.synchronize()
    with pytest.raises(MeshError, match=r"has 5 boundary curves: a structured layout needs four-sided"):
        transfinite_layout({tag: 0.25 for _, tag in out})
