"""The yoke (A-frame): checks, closed-form mass, seats at the panel's hinge positions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.errors import InputError
from meshes import panel, registry
from meshes.checks import check_model, group_centroid, group_measure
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
from tests.meshes.roundoff import measure_bound
from tests.tolerances import EPS, gamma

RHO = {"aluminium": LIBRARY["aluminium"].rho}
COARSE = 0.08  # m: two bar widths; about a hundred cells
VARIANTS = [
    pytest.param(MeshOptions(hex=True, order=1, size=COARSE), id="hex-q1"),
    pytest.param(MeshOptions(hex=True, order=2, size=COARSE), id="hex-q2"),
    pytest.param(MeshOptions(hex=False, order=1, size=COARSE), id="tet-p1"),
    pytest.param(MeshOptions(hex=False, order=2, size=COARSE), id="tet-p2"),
]
# Flat faces: the mesh's volumes, areas and centroids are the geometry's up to the round-off that
# tests/meshes/roundoff.measure_bound bounds from the mesh (~1e-12 to 1e-11 relative here). The closed
# forms (YokeDims.area, .patches) chain at most 12 roundings of the dimensions (hypot, the leg's
# inner edge 0.475 − 0.022 m: no cancellation to speak of): γ_12 relative, γ_12·X on a coordinate,
# X the yoke's largest distance from the origin (1.25 m by default). A missing leg piece or cross bar
# is 1e-2 of the volume or more.
CLOSED_FORM = gamma(12)


def x_yoke(**dims) -> float:
    """The yoke's largest in-plane distance from the origin (m), an upper bound of its coordinates' size."""
    d = {**DEFAULTS, **dims}
    return float(np.hypot(max(d["tip_x"], d["root_x"]) + d["seat_width"] / 2, d["length"]) + d["bar_height"])


X_YOKE = x_yoke()


def check():
    return check_model(required_volumes=("aluminium",), required_surfaces=INTERFACES)


def shoelace(points) -> float:
    x, y = np.asarray(points).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def shoelace_bound(points) -> float:
    """Absolute round-off bound (m^2) of shoelace(points) against the exact polygon.

    The two 4-term dot products and their difference: γ_5·Σ|x_i y_(i+1)| + |y_i x_(i+1)| over 2 — terms of
    size |x||y| (~0.7 m^2) for areas of ~4e-3 m^2, a cancellation of ~100 that a bound relative to the area
    leaves out. The vertices (YokeDims.pieces: <= 10 roundings of coordinates <= X) move the area by
    Σ |∂A/∂x_i| δ with |∂A/∂x_i| = |y_(i+1) − y_(i−1)|/2 (and alike for y).
    """
    x, y = np.asarray(points, dtype=float).T
    terms = np.abs(x * np.roll(y, -1)).sum() + np.abs(y * np.roll(x, -1)).sum()
    sensitivity = (np.abs(np.roll(y, -1) - np.roll(y, 1)).sum() + np.abs(np.roll(x, -1) - np.roll(x, 1)).sum()) / 2
    return gamma(5) * terms / 2 + gamma(10) * float(np.abs(np.asarray(points)).max()) * sensitivity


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


@pytest.mark.roundoff
@pytest.mark.parametrize("options", [VARIANTS[1], VARIANTS[3]])
def test_mass_equals_the_closed_form(session, options):
    build_yoke(options)
    volume = nominal_volumes()["aluminium"]
    rel = measure_bound(3, "aluminium").rel(volume) + CLOSED_FORM
    assert group_measure(3, "aluminium") == pytest.approx(volume, rel=rel)
    # one more rounding on each side for ρ·V
    assert group_measure(3, "aluminium") * RHO["aluminium"] == pytest.approx(nominal_mass(RHO)["total"],
                                                                          rel=rel + gamma(2))


@pytest.mark.roundoff
@pytest.mark.parametrize("hexa", [True, False], ids=["hex", "tet"])
def test_other_dimensions_mesh_and_keep_the_closed_form(session, hexa):
    # legs converging towards the tip, cross bar near the root
    dims = {"tip_x": 0.2, "root_x": 0.6, "crossbar_y": 0.3, "bar_height": 0.05, "length": 1.2}
    build_yoke(MeshOptions(hex=hexa, size=COARSE), **dims)
    check()
    volume = nominal_volumes(**dims)["aluminium"]
    assert group_measure(3, "aluminium") == pytest.approx(volume, rel=measure_bound(3, "aluminium").rel(volume)
                                                          + CLOSED_FORM)
    for name, patch in interface_patches(**dims).items():
        atol = measure_bound(2, name).centroid + CLOSED_FORM * x_yoke(**dims)   # a seat one cell off: 4 cm
        np.testing.assert_allclose(group_centroid(2, name), patch.centroid, rtol=0, atol=atol, err_msg=name)


@pytest.mark.roundoff
@pytest.mark.parametrize(
    "dims", [{}, {"tip_x": 0.2, "root_x": 0.6, "crossbar_y": 0.3}, {"bar_width": 0.03, "length": 1.4}]
)
def test_closed_form_area_equals_the_layout_polygons(dims):
    # an independent sum: the shoelace areas of the (non-overlapping) layout pieces
    d = yoke_dims(**dims)
    pieces = d.pieces()
    assert all(shoelace(quad) > 0 for _, quad in pieces)  # counter-clockwise, not degenerate
    # both sides within their round-off of the exact area: the shoelace sums (shoelace_bound per piece,
    # γ_n over the n pieces) and the closed form (γ_12); ~5e-13 relative, where a piece missing or
    # overlapping is 1e-2 or more
    total = sum(shoelace(quad) for _, quad in pieces)
    bound = sum(shoelace_bound(quad) for _, quad in pieces) + gamma(len(pieces)) * total + CLOSED_FORM * d.area()
    assert d.area() == pytest.approx(total, abs=bound)


@pytest.mark.roundoff
def test_seats_have_their_closed_form_areas_and_centroids(session):
    build_yoke(MeshOptions(hex=True, size=COARSE))
    for name, patch in interface_patches().items():
        bound = measure_bound(2, name)
        assert group_measure(2, name) == pytest.approx(patch.area, rel=bound.rel(patch.area) + CLOSED_FORM), name
        np.testing.assert_allclose(group_centroid(2, name), patch.centroid, rtol=0,
                                   atol=bound.centroid + CLOSED_FORM * X_YOKE, err_msg=name)


@pytest.mark.roundoff
def test_tip_seats_meet_the_panel_brackets_face_to_face():
    # the placement documented in meshes/yoke.py: panel origin at
    # (-length_p / 2, length + bracket_length, bar_height / 2 - thickness / 2)
    y, p = interface_patches(), panel.interface_patches()
    P = panel.DEFAULTS
    offset = np.array([-P["length"] / 2, DEFAULTS["length"] + P["bracket_length"],
                       DEFAULTS["bar_height"] / 2 - P["thickness"] / 2])
    for tip, hinge in (("tip_a", "hinge_y0_a"), ("tip_b", "hinge_y0_b")):
        # closed forms of at most 2 roundings each, then the sum: within γ_4 of the terms' magnitudes
        atol = gamma(4) * float(np.max(np.abs(p[hinge].centroid) + np.abs(offset)))
        np.testing.assert_allclose(np.add(p[hinge].centroid, offset), y[tip].centroid, rtol=0, atol=atol)
        np.testing.assert_array_equal(p[hinge].normal, -np.asarray(y[tip].normal))  # facing each other (±1, 0)
    # root seats closer: root_x − (−root_x) = 2 root_x is exact in IEEE arithmetic
    assert y["root_b"].centroid[0] - y["root_a"].centroid[0] == 2 * DEFAULTS["root_x"] == 0.5


@pytest.mark.roundoff
def test_legs_run_from_seat_centre_to_seat_centre():
    d = yoke_dims()
    # axis_x(y) = root_x + (tip_x − root_x)·y/L: exact at y = 0, 4 roundings of terms <= |root| + |tip − root| at L
    assert d.axis_x(0.0) == d.root_x
    assert d.axis_x(d.length) == pytest.approx(d.tip_x, abs=gamma(4) * (d.root_x + abs(d.tip_x - d.root_x)))
    # horizontal width of a slanted bar of width w: w / cos(angle). half_width is 4 roundings (hypot to
    # an ulp); atan2 to an ulp, through cos (relative conditioning angle·tan(angle)), the division: γ_8 in all
    angle = math.atan2(d.tip_x - d.root_x, d.length)
    rel = gamma(8) + EPS * angle * abs(math.tan(angle))
    assert 2 * d.half_width == pytest.approx(d.bar_width / math.cos(angle), rel=rel)


@pytest.mark.roundoff
def test_nominal_mass_of_the_default_yoke():
    m = nominal_mass(RHO)["total"]
    # by hand: blocks 4 * 0.1 * 0.04, legs 2 * (0.04 * sqrt(1 + 0.45^2)) * 0.92,
    # cross bar 0.04 * 2 * (0.25 + 0.45 * 0.5 - 0.02 * sqrt(1 + 0.45^2)); all * 0.04 m * 2700 kg/m^3
    # Both sides are chains of at most 12 roundings of positive terms (0.475 − wh/2 cancels by 1.05 at
    # most) from the same decimal dimensions: each within γ_12 of the exact value.
    wh = 0.04 * math.sqrt(1 + 0.45**2)
    area = 4 * 0.1 * 0.04 + 2 * wh * 0.92 + 0.04 * 2 * (0.475 - wh / 2)
    assert m == pytest.approx(area * 0.04 * 2700.0, rel=2 * CLOSED_FORM)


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
