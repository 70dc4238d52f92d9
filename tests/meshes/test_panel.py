"""The solar-array panel: checks, closed-form masses, patches at their places, element kinds."""
from __future__ import annotations

import gmsh
import numpy as np
import pytest

from core.errors import InputError
from meshes import registry
from meshes.checks import check_model, group_centroid, group_measure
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
from tests.meshes.roundoff import NODE, QUALITY_EVAL, measure_bound
from tests.tolerances import gamma

MATERIALS = ("panel_sandwich", "aluminium")
RHO = {m: LIBRARY[m].rho for m in MATERIALS}
COARSE = 0.3  # m: a few hundred cells, well under a second per mesh
VARIANTS = [
    pytest.param(MeshOptions(hex=True, order=1, size=COARSE), id="hex-q1"),
    pytest.param(MeshOptions(hex=True, order=2, size=COARSE), id="hex-q2"),
    pytest.param(MeshOptions(hex=False, order=1, size=COARSE), id="tet-p1"),
    pytest.param(MeshOptions(hex=False, order=2, size=COARSE), id="tet-p2"),
]
# Flat faces: element volumes and areas add up to the geometry's exactly, up to the round-off that
# tests/meshes/roundoff.measure_bound bounds from the mesh itself (gmsh's tabulated Gauss weights, each
# cell's det J with its cancellation X/h, γ_n over the Gauss terms; 1e-12 to 3e-11 relative on these
# meshes). A geometric error is far larger: a missing bracket is 2.7e-2 of the aluminium.
# The closed forms (PanelDims.volumes, .patches) are products and sums of at most 4 roundings of the
# dimensions, without cancellation: γ_4 relative; a centroid coordinate within γ_4·X of its value,
# X = 2.8 m the panel's largest distance from the origin (brackets included).
CLOSED_FORM = gamma(4)
X_PANEL = float(np.hypot(DEFAULTS["length"], DEFAULTS["width"] + 2 * DEFAULTS["bracket_length"]))


def volume_rel(name: str, nominal: float) -> float:
    """Relative round-off bound of group_measure(3, name) against the closed form ``nominal``."""
    return measure_bound(3, name).rel(nominal) + CLOSED_FORM


def check():
    return check_model(required_volumes=MATERIALS, required_surfaces=INTERFACES)


@pytest.mark.parametrize("options", VARIANTS)
def test_variants_pass_the_mesh_checks(session, options):
    build_panel(options)
    report = check()
    assert report.cell_type == ("hexahedron" if options.hex else "tetrahedron")
    assert report.order == options.order
    assert set(report.surfaces) == set(INTERFACES)


@pytest.mark.roundoff
def test_default_mesh_is_q2_hexahedra_and_passes_the_checks(session, q):
    assert registry.default_options("panel") == DEFAULT_OPTIONS
    assert DEFAULT_OPTIONS.hex and DEFAULT_OPTIONS.order == 2 and DEFAULT_OPTIONS.layers == 2
    build_panel(DEFAULT_OPTIONS)
    report = check()
    assert q.cell_type_names() == {"Hexahedron 27"}  # only hexahedra: no prism or wedge left
    # rectangular boxes: scaled Jacobian 1 up to its evaluation's round-off (QUALITY_EVAL, 7e-15);
    # a cell sheared by the layout would score below 1 by its shear
    assert report.worst_quality == pytest.approx(1.0, abs=QUALITY_EVAL)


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
    # Grouping by z to 1e-9 m: the nodes of one level differ by round-off (~ε·X = 5e-16 m) and the
    # levels by t/(2 layers) >= 4e-3 m, both six orders of magnitude away (flange nodes start above t).
    levels = np.unique(np.round(z[z <= DEFAULTS["thickness"] + 1e-9], 9))
    assert len(levels) == 2 * layers + 1  # order 2: corner and mid-edge node levels


@pytest.mark.roundoff
@pytest.mark.parametrize("options", [VARIANTS[1], VARIANTS[3]])
def test_mass_equals_the_closed_form(session, options):
    build_panel(options)
    volumes = nominal_volumes()
    rel = {name: volume_rel(name, volumes[name]) for name in MATERIALS}
    for name in MATERIALS:
        assert group_measure(3, name) == pytest.approx(volumes[name], rel=rel[name]), name
    mass = {name: group_measure(3, name) * RHO[name] for name in MATERIALS}
    expected = nominal_mass(RHO)
    # each mass within its volume's bound (one more rounding for ρ·V), the two-term sums γ_2
    bound = sum(mass[n] * (rel[n] + gamma(2)) for n in MATERIALS) + gamma(2) * expected["total"]
    assert sum(mass.values()) == pytest.approx(expected["total"], abs=bound)
    # the sandwich's specified areal mass is 3 kg/m^2 to 1 % (120 kg/m^3 x 0.025 m);
    # total = 3 kg/m^2 * area + appendages
    area = DEFAULTS["length"] * DEFAULTS["width"]
    appendages = expected["aluminium"]
    assert sum(mass.values()) == pytest.approx(3.0 * area + appendages, rel=0.01)
    assert mass["panel_sandwich"] / area == pytest.approx(3.0, rel=0.01)


@pytest.mark.roundoff
@pytest.mark.parametrize("options", [VARIANTS[0], VARIANTS[3]])
def test_interface_patches_have_their_closed_form_areas_and_centroids(session, options):
    build_panel(options)
    patches = interface_patches()
    assert set(patches) == set(INTERFACES)
    for name, patch in patches.items():
        bound = measure_bound(2, name)
        assert group_measure(2, name) == pytest.approx(patch.area, rel=bound.rel(patch.area) + CLOSED_FORM), name
        # flat patches: the centroid is exact up to the round-off of the mesh integral (~1e-11 m) and of
        # the closed form; a patch one cell off is centimetres away
        np.testing.assert_allclose(group_centroid(2, name), patch.centroid, rtol=0,
                                   atol=bound.centroid + CLOSED_FORM * X_PANEL, err_msg=name)


@pytest.mark.roundoff
def test_centre_marker_is_a_small_square_at_the_panel_centre(session):
    build_panel(MeshOptions(hex=True, size=COARSE))
    L, W, t = DEFAULTS["length"], DEFAULTS["width"], DEFAULTS["thickness"]
    bound = measure_bound(2, "centre")
    np.testing.assert_allclose(group_centroid(2, "centre"), [L / 2, W / 2, t], rtol=0,
                               atol=bound.centroid + CLOSED_FORM * X_PANEL)
    area = DEFAULTS["marker_size"] ** 2
    assert group_measure(2, "centre") == pytest.approx(area, rel=bound.rel(area) + CLOSED_FORM)
    # a patch of its own in the top face: every node of it on z = t within the square. A node on the
    # exact geometry is within NODE·X (NODE = γ_16: a chain of <= 16 flops; 8e-15 m here) of it; the
    # nearest node off the patch is a cell (>= 6 mm) away.
    ptag = dict((gmsh.model.getPhysicalName(2, p), p) for _, p in gmsh.model.getPhysicalGroups(2))["centre"]
    nodes, _ = gmsh.model.mesh.getNodesForPhysicalGroup(2, ptag)
    xyz = np.array([gmsh.model.mesh.getNode(n)[0] for n in nodes])
    slack = NODE * X_PANEL + CLOSED_FORM * X_PANEL   # the node's error and that of L/2, W/2, marker/2
    half = DEFAULTS["marker_size"] / 2 + slack
    assert np.all(np.abs(xyz[:, 2] - t) <= slack) and np.all(np.abs(xyz[:, 0] - L / 2) <= half)
    assert np.all(np.abs(xyz[:, 1] - W / 2) <= half)


@pytest.mark.roundoff
def test_brackets_sit_at_their_hinge_positions():
    L, W = DEFAULTS["length"], DEFAULTS["width"]
    p = interface_patches(bracket_x=0.5)
    # L/2 ± 0.5 is one rounding of numbers <= 1.6 m whichever way it is evaluated: γ_2·(L/2 + 0.5)
    np.testing.assert_allclose([p["hinge_y0_a"].centroid[0], p["hinge_y0_b"].centroid[0]], [L / 2 - 0.5, L / 2 + 0.5],
                               rtol=0, atol=gamma(2) * (L / 2 + 0.5))
    assert p["hinge_y0_a"].centroid[1] < 0 < W < p["hinge_y1_a"].centroid[1]  # outside the hinge edges
    assert p["hinge_y0_a"].normal == (0.0, -1.0, 0.0) and p["hinge_y1_b"].normal == (0.0, 1.0, 0.0)


@pytest.mark.roundoff
@pytest.mark.parametrize("hexa", [True, False], ids=["hex", "tet"])
def test_other_dimensions_mesh_and_keep_the_closed_form(session, hexa):
    # the flange edges cut through the marker's columns and the brackets move
    dims = {"flange_x": 0.04, "bracket_x": 0.9, "thickness": 0.03, "flange_height": 0.03, "marker_size": 0.08}
    build_panel(MeshOptions(hex=hexa, size=COARSE), **dims)
    check()
    volumes = nominal_volumes(**dims)
    for name in MATERIALS:
        assert group_measure(3, name) == pytest.approx(volumes[name], rel=volume_rel(name, volumes[name])), name
    for name, patch in interface_patches(**dims).items():
        rel = measure_bound(2, name).rel(patch.area) + CLOSED_FORM
        assert group_measure(2, name) == pytest.approx(patch.area, rel=rel), name


@pytest.mark.roundoff
def test_nominal_mass_of_the_default_panel():
    # Products and sums of positive numbers: the code's and this test's expressions are each within γ_n
    # of the exact value, n their roundings (3 for the sandwich, 8 for the aluminium); a wrong dimension
    # or density is off by percents.
    m = nominal_mass(RHO)
    assert m["panel_sandwich"] == pytest.approx(2.2 * 1.6 * 0.025 * 120.0, rel=2 * gamma(3))
    # 4 brackets 0.08 x 0.06 x 0.025 m and 2 flanges 0.12 x 0.005 x 0.05 m of aluminium
    assert m["aluminium"] == pytest.approx((4 * 0.08 * 0.06 * 0.025 + 2 * 0.12 * 0.005 * 0.05) * 2700.0,
                                           rel=2 * gamma(8))
    assert m["total"] == pytest.approx(m["panel_sandwich"] + m["aluminium"], rel=gamma(1))  # one 2-term sum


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
    from core.errors import MeshError
    from meshes.gmsh_tools import transfinite_layout

    occ = gmsh.model.occ
    cells = [occ.addRectangle(0, 0, 0, 1, 1), occ.addRectangle(1, 0, 0, 1, 1), occ.addRectangle(0, 1, 0, 2, 1)]
    out, _ = occ.fragment([(2, c) for c in cells], [])
    occ.synchronize()
    with pytest.raises(MeshError, match=r"has 5 boundary curves: a structured layout needs four-sided"):
        transfinite_layout({tag: 0.25 for _, tag in out})
