"""The yoke (A-frame): checks, closed-form mass, seats at the panel's hinge positions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from meshes import panel, registry
from meshes.checks import check_model, group_centroid, group_measure
from meshes.errors import InputError
from meshes.options import MeshOptions
from meshes.yoke import (
    DEFAULT_OPTIONS,
    DEFAULTS,
    INTERFACES,
    build_yoke,
    interface_patches,
    nominal_mass,
    nominal_volumes,
    yoke_dims,
)
from reference.materials import LIBRARY

RHO = {"aluminium": LIBRARY["aluminium"].rho}
COARSE = 0.08  # m: two bar widths; about a hundred cells
VARIANTS = [
    pytest.param(MeshOptions(hex=True, order=1, size=COARSE), id="hex-q1"),
    pytest.param(MeshOptions(hex=True, order=2, size=COARSE), id="hex-q2"),
    pytest.param(MeshOptions(hex=False, order=1, size=COARSE), id="tet-p1"),
    pytest.param(MeshOptions(hex=False, order=2, size=COARSE), id="tet-p2"),
]
RTOL = 1e-9  # flat faces: exact up to rounding and gmsh's Gauss weights (see test_panel.py)


def check():
    return check_model(required_volumes=("aluminium",), required_surfaces=INTERFACES)


def shoelace(points) -> float:
    x, y = np.asarray(points).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@pytest.mark.parametrize("options", VARIANTS)
def test_variants_pass_the_mesh_checks(session, options, q):
    build_yoke(options)
    report = check()
    assert report.cell_type == ("hexahedron" if options.hex else "tetrahedron")
    assert report.order == options.order
    if options.hex:
        assert q.cell_type_names() <= {"Hexahedron 8", "Hexahedron 27"}


def test_default_mesh_is_q2_hexahedra_and_passes_the_checks(session, q):
    assert registry.default_options("yoke") == DEFAULT_OPTIONS
    build_yoke(DEFAULT_OPTIONS)
    report = check()
    assert q.cell_type_names() == {"Hexahedron 27"}
    assert 20e3 <= 3 * report.n_nodes <= 40e3  # the documented default: about 27k vector DOFs


@pytest.mark.parametrize("options", [VARIANTS[1], VARIANTS[3]])
def test_mass_equals_the_closed_form(session, options):
    build_yoke(options)
    volume = nominal_volumes()["aluminium"]
    assert group_measure(3, "aluminium") == pytest.approx(volume, rel=RTOL)
    assert group_measure(3, "aluminium") * RHO["aluminium"] == pytest.approx(nominal_mass(RHO)["total"], rel=RTOL)


@pytest.mark.parametrize("hexa", [True, False], ids=["hex", "tet"])
def test_other_dimensions_mesh_and_keep_the_closed_form(session, hexa):
    # legs converging towards the tip, cross bar near the root
    dims = {"tip_x": 0.2, "root_x": 0.6, "crossbar_y": 0.3, "bar_height": 0.05, "length": 1.2}
    build_yoke(MeshOptions(hex=hexa, size=COARSE), **dims)
    check()
    assert group_measure(3, "aluminium") == pytest.approx(nominal_volumes(**dims)["aluminium"], rel=RTOL)
    for name, patch in interface_patches(**dims).items():
        np.testing.assert_allclose(group_centroid(2, name), patch.centroid, atol=1e-9, err_msg=name)


@pytest.mark.parametrize(
    "dims", [{}, {"tip_x": 0.2, "root_x": 0.6, "crossbar_y": 0.3}, {"bar_width": 0.03, "length": 1.4}]
)
def test_closed_form_area_equals_the_layout_polygons(dims):
    # an independent sum: the shoelace areas of the (non-overlapping) layout pieces
    d = yoke_dims(**dims)
    pieces = d.pieces()
    assert all(shoelace(quad) > 0 for _, quad in pieces)  # counter-clockwise, not degenerate
    assert d.area() == pytest.approx(sum(shoelace(quad) for _, quad in pieces), rel=1e-13)


def test_seats_have_their_closed_form_areas_and_centroids(session):
    build_yoke(MeshOptions(hex=True, size=COARSE))
    for name, patch in interface_patches().items():
        assert group_measure(2, name) == pytest.approx(patch.area, rel=RTOL), name
        np.testing.assert_allclose(group_centroid(2, name), patch.centroid, atol=1e-9, err_msg=name)


def test_tip_seats_meet_the_panel_brackets_face_to_face():
    # the placement documented in meshes/yoke.py: panel origin at
    # (-length_p / 2, length + bracket_length, bar_height / 2 - thickness / 2)
    y, p = interface_patches(), panel.interface_patches()
    P = panel.DEFAULTS
    offset = np.array([-P["length"] / 2, DEFAULTS["length"] + P["bracket_length"],
                       DEFAULTS["bar_height"] / 2 - P["thickness"] / 2])
    for tip, hinge in (("tip_a", "hinge_y0_a"), ("tip_b", "hinge_y0_b")):
        np.testing.assert_allclose(np.add(p[hinge].centroid, offset), y[tip].centroid, atol=1e-12)
        np.testing.assert_allclose(p[hinge].normal, -np.asarray(y[tip].normal))  # facing each other
    assert y["root_b"].centroid[0] - y["root_a"].centroid[0] == pytest.approx(0.5)  # root seats closer


def test_legs_run_from_seat_centre_to_seat_centre():
    d = yoke_dims()
    assert d.axis_x(0.0) == pytest.approx(d.root_x) and d.axis_x(d.length) == pytest.approx(d.tip_x)
    # horizontal width of a slanted bar of width w: w / cos(angle)
    angle = math.atan2(d.tip_x - d.root_x, d.length)
    assert 2 * d.half_width == pytest.approx(d.bar_width / math.cos(angle), rel=1e-14)


def test_nominal_mass_of_the_default_yoke():
    m = nominal_mass(RHO)["total"]
    # by hand: blocks 4 * 0.1 * 0.04, legs 2 * (0.04 * sqrt(1 + 0.45^2)) * 0.92,
    # cross bar 0.04 * 2 * (0.25 + 0.45 * 0.5 - 0.02 * sqrt(1 + 0.45^2)); all * 0.04 m * 2700 kg/m^3
    wh = 0.04 * math.sqrt(1 + 0.45**2)
    area = 4 * 0.1 * 0.04 + 2 * wh * 0.92 + 0.04 * 2 * (0.475 - wh / 2)
    assert m == pytest.approx(area * 0.04 * 2700.0, rel=1e-12)


@pytest.mark.parametrize(
    "dims, match",
    [
        ({"lenth": 1.0}, r"unknown dimension\(s\) lenth \(known: length, root_x"),
        ({"bar_height": 0.0}, r"`bar_height` = 0.0: must be a positive length in m \(default 0.04\)"),
        ({"root_x": 0.04}, r"`root_x` = 0.04 m makes the two seat blocks.*larger than 0.05 m"),
        ({"crossbar_y": 0.02}, r"`crossbar_y` = 0.02 m puts the cross bar.*within \(0.06, 0.94\)"),
        ({"seat_width": 0.07}, r"leave the seat blocks' inner faces.*make `seat_width` larger"),
    ],
)
def test_bad_dimensions_name_the_input_and_the_fix(dims, match):
    with pytest.raises(InputError, match=match):
        nominal_volumes(**dims)


def test_registry_builds_and_writes_the_yoke(tmp_path):
    report = registry.write_mesh("yoke", MeshOptions(hex=True, size=COARSE), {"length": 1.2}, tmp_path / "y.msh")
    assert (tmp_path / "y.msh").is_file() and set(report.surfaces) == set(INTERFACES)
