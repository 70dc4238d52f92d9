"""The anti-roll bar: centre line, checks, closed-form volume, patches at their points."""
from __future__ import annotations

import math

import gmsh
import numpy as np
import pytest

from meshes import registry
from meshes.antiroll_bar import (ANTIROLL_POINTS, DEFAULTS, INTERFACES, build_antiroll_bar, centre_line,
                                 centre_line_points)
from meshes.checks import check_model, group_centroid, group_measure
from meshes.errors import InputError
from meshes.options import MeshOptions

R = DEFAULTS["diameter"] / 2
SIZE = DEFAULTS["diameter"] / 2  # the builder's default size
PATCH_POINTS = {"p1": 1, "p7": 7, "p14": 14, "p20": 20}
VARIANTS = [
    pytest.param(MeshOptions(), id="tet-p2"),
    pytest.param(MeshOptions(order=1), id="tet-p1"),
    pytest.param(MeshOptions(hex=True, order=1), id="hex-p1"),
    pytest.param(MeshOptions(hex=True, order=2), id="hex-p2"),
]


# -- the centre line ------------------------------------------------------------


def test_twenty_points_mirror_symmetric_and_spatial():
    p = centre_line_points()
    assert p.shape == (20, 3)
    np.testing.assert_array_equal(p, ANTIROLL_POINTS)
    np.testing.assert_allclose(p[:10], p[::-1][:10] * [1, -1, 1], atol=1e-15)
    # truly spatial: no plane holds the points; the best-fit plane (least
    # squares) misses some of them by more than a rod diameter
    centred = p - p.mean(axis=0)
    normal = np.linalg.svd(centred)[2][-1]
    assert np.abs(centred @ normal).max() > DEFAULTS["diameter"]
    # bushing seats 7 and 14 on the central section, bushing_spacing apart
    np.testing.assert_allclose(p[6], [0, -0.36, 0], atol=1e-15)
    np.testing.assert_allclose(p[13], [0, 0.36, 0], atol=1e-15)


def test_overall_shape_is_a_front_anti_roll_bar():
    line = centre_line()
    pts = np.array([s.at(t) for s in line.segments for t in np.linspace(0, s.length, 9)])
    width = pts[:, 1].max() - pts[:, 1].min() + DEFAULTS["diameter"]
    arm = pts[:, 0].max() - pts[:, 0].min()
    assert 1.0 <= width <= 1.2 and 0.25 <= arm <= 0.3, (width, arm)


def test_segments_join_smoothly_with_realistic_bends():
    line = centre_line()
    segs = line.segments
    for a, b in zip(segs, segs[1:]):
        np.testing.assert_allclose(a.end, b.start, atol=1e-14)
        np.testing.assert_allclose(a.t_end, b.t_start, atol=1e-14)  # tangent-continuous (G1)
    arcs = [s for s in segs if s.kind == "arc"]
    assert len(arcs) == 4
    for arc in arcs:
        assert 3 * DEFAULTS["diameter"] <= arc.radius <= 4 * DEFAULTS["diameter"]
        for t in np.linspace(0, arc.length, 7):
            assert np.linalg.norm(arc.at(t) - arc.centre) == pytest.approx(arc.radius, rel=1e-14)
        np.testing.assert_allclose(arc.at(arc.length), arc.end, atol=1e-14)
    assert line.length == pytest.approx(sum(s.length for s in segs))


def test_points_lie_on_the_centre_line():
    line = centre_line()
    dense = np.array([s.at(t) for s in line.segments for t in np.linspace(0, s.length, 2001)])
    for k, point in enumerate(centre_line_points(), start=1):
        # sampled every <= 0.34 mm: the nearest sample lies within half that
        assert np.min(np.linalg.norm(dense - point, axis=1)) < 2e-4, k
    # end seats: point 1 and 20 lie seat_length/2 from the rod ends
    assert np.linalg.norm(ANTIROLL_POINTS[0] - line.segments[0].start) == pytest.approx(0.02, rel=1e-12)
    assert np.linalg.norm(ANTIROLL_POINTS[19] - line.segments[-1].end) == pytest.approx(0.02, rel=1e-12)


def test_dimensions_change_the_points():
    p = centre_line_points(bushing_spacing=0.6, arm_length=0.3)
    assert p[13][1] == pytest.approx(0.3)
    arm = np.array([0.3, 0.0, -DEFAULTS["arm_drop"]])  # corner of bend 2 to the rod end
    assert p[19][0] == pytest.approx(0.3 - 0.02 * arm[0] / np.linalg.norm(arm), rel=1e-12)  # seat_length/2 back


@pytest.mark.parametrize("dims, message", [
    ({"bend_radius": 0.01}, r"`bend_radius` = 0.01 is below the diameter"),
    ({"bushing_spacing": 0.9}, r"`bushing_spacing` = 0.9: the bushing seats .* must lie on the straight central"),
    ({"arm_length": 0.1, "arm_drop": 0.0}, r"left arm('s straight| is shorter)"),
    ({"diameter": -0.019}, r"`diameter` = -0.019: must be a positive length"),
    ({"lenght": 1.0}, r"unknown dimension\(s\) lenght"),
    ({"arm_drop": 0.5}, r"`arm_drop` = 0.5: must be smaller than `arm_length`"),
    ({"material": "no such"}, r"`material` = 'no such'"),
    ({"crank_width": 0.0, "crank_rise": 0.0}, r"`crank_width` and `crank_rise` are both 0"),
])
def test_bad_dimensions(dims, message):
    with pytest.raises(InputError, match=message):
        centre_line(**dims)


# -- the mesh -------------------------------------------------------------------


def _rim_angles(line) -> np.ndarray:
    """Angles (rad) subtended by the mesh segments of the rod's circular rim at its left end.

    Every section of the sweep is a copy of this one.
    """
    c = line.segments[0].start
    lo, hi = c - 1.01 * R, c + 1.01 * R
    found = gmsh.model.getEntitiesInBoundingBox(*lo, *hi, 1)
    angles = []
    for _, curve in found:
        if gmsh.model.getType(1, curve) != "Circle":
            continue
        _, tags, nodes = gmsh.model.mesh.getElements(1, curve)
        for pair in np.asarray(nodes[0]).reshape(len(tags[0]), -1)[:, :2]:
            a, b = (np.asarray(gmsh.model.mesh.getNode(int(n))[0]) - c for n in pair)
            angles.append(math.acos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)))
    assert sum(angles) == pytest.approx(2 * math.pi, rel=1e-12)  # the whole rim, once
    return np.array(angles)


def _discrete_volume(line, alpha: np.ndarray, order: int) -> float:
    """Volume (m^3) of the swept mesh in closed form, for rim segment angles ``alpha``.

    Section: order 1 is the inscribed polygon, r^2/2 sum sin(a); order 2 adds a
    parabolic cap per rim segment (mid-node on the arc): 2/3 chord x sagitta =
    4/3 r^2 sin(a/2) (1 - cos(a/2)). Straights: section x length. A bend of
    angle theta in k layers of phi = theta/k: the section swept about the bend
    axis by a straight (order 1) or parabolic (order 2) path in each layer,
    volume = section x R x k x (sin(phi) [+ 8/3 sin(phi/2) (1 - cos(phi/2))]),
    R the centroid's distance from the axis (the section is symmetric).
    """
    area = 0.5 * R * R * np.sin(alpha).sum()
    if order == 2:
        area += R * R * (4 / 3 * np.sin(alpha / 2) * (1 - np.cos(alpha / 2))).sum()
    path = 0.0
    for seg in line.segments:
        if seg.kind == "line":
            path += seg.length
        else:
            k = max(1, math.ceil(seg.length / SIZE - 1e-9))
            phi = seg.angle / k
            chord = math.sin(phi) + (8 / 3 * math.sin(phi / 2) * (1 - math.cos(phi / 2)) if order == 2 else 0.0)
            path += seg.radius * k * chord
    return area * path


@pytest.mark.parametrize("options", VARIANTS)
def test_default_bar_passes_checks_and_has_the_closed_form_volume(session, q, options):
    build_antiroll_bar(options)
    report = check_model(required_volumes=["steel"], required_surfaces=INTERFACES)
    cell = "Hexahedron" if options.hex else "Tetrahedron"
    nodes = {(cell, 1): 8 if options.hex else 4, (cell, 2): 27 if options.hex else 10}[(cell, options.order)]
    assert q.cell_type_names() == {f"{cell} {nodes}"}  # one cell type: no prisms left over
    # a few tens of thousands of DOFs at most (3 per node) at order 2
    assert 3 * report.n_nodes < 70_000, report.summary()
    assert report.worst_quality > 0.3, report.summary()

    line = centre_line()
    alpha = _rim_angles(line)
    volume = group_measure(3, "steel")
    # Pappus: a disk swept along a curve of curvature radius > r has volume pi r^2 L.
    exact = math.pi * R * R * line.length
    # The mesh has the inscribed section: at order 1 the polygon loses
    # 1 - sin(a)/a of the area (10.0 % for 8 rim segments), at order 2 the
    # parabolic caps leave about a^4/480 (0.08 %); bends lose phi^2/6 of their
    # share at order 1. These bound the relative deficit:
    a, phi = alpha.max(), SIZE / min(s.radius for s in line.segments if s.kind == "arc")
    bound = (1 - math.sin(a) / a) + phi ** 2 / 6 if options.order == 1 else a ** 4 / 480 + 1e-4
    assert 0 < 1 - volume / exact < bound, (volume / exact, bound)
    # ... and the discrete closed form is met: exactly at order 1 (straight-sided
    # cells; round-off over ~10^3 cells), to 1e-4 at order 2, where gmsh places
    # the mid-nodes of the bends' swept edges by projection onto the torus rather
    # than at the parametric middle (seen: 1.5e-5 for tetrahedra, 1.1e-6 for
    # hexahedra at the default size, shrinking like h^3).
    rtol = 1e-12 if options.order == 1 else 1e-4
    assert volume == pytest.approx(_discrete_volume(line, alpha, options.order), rel=rtol)


@pytest.mark.parametrize("options", [pytest.param(MeshOptions(order=1), id="tet-p1"),
                                     pytest.param(MeshOptions(hex=True, order=2), id="hex-p2")])
def test_patches_centred_on_their_points(session, options):
    build_antiroll_bar(options)
    line = centre_line()
    alpha = _rim_angles(line)
    for name, k in PATCH_POINTS.items():
        # Each seat's lateral surface is symmetric under a quarter turn about the
        # rod axis (four identical quarter arcs) and about its middle: its
        # centroid is the point up to round-off.
        np.testing.assert_allclose(group_centroid(2, name), ANTIROLL_POINTS[k - 1], rtol=0, atol=1e-9, err_msg=name)
        area = group_measure(2, name)
        if options.order == 1:
            # the inscribed prism's lateral area: perimeter sum 2 r sin(a/2) times seat_length
            assert area == pytest.approx((2 * R * np.sin(alpha / 2)).sum() * 0.04, rel=1e-12), name
        else:
            assert area == pytest.approx(2 * math.pi * R * 0.04, rel=1e-3), name  # parabolic rim: ~a^4 deficit


def test_hex_size_sets_section_and_layers(session, q):
    size = DEFAULTS["diameter"] / 4
    build_antiroll_bar(MeshOptions(hex=True, order=1, size=size))
    line = centre_line()
    n_quarter = max(2, math.ceil(math.pi * R / 2 / size - 1e-9))
    n_radial = max(1, math.ceil(R / 2 / size - 1e-9))
    per_section = n_quarter ** 2 + 4 * n_quarter * n_radial
    layers = sum(max(1, math.ceil(s.length / size - 1e-9)) for s in line.segments)
    assert q.n_cells() == per_section * layers
    assert len(_rim_angles(line)) == 4 * n_quarter


def test_write_mesh_through_the_registry(tmp_path):
    path = tmp_path / "arb.msh"
    report = registry.write_mesh("antiroll_bar", MeshOptions(hex=True, order=1), {"arm_length": 0.3}, path)
    assert set(report.surfaces) == set(INTERFACES) and list(report.volumes) == ["steel"]
    assert path.exists()
