"""The anti-roll bar: centre line, checks, closed-form volume, patches at their points."""
from __future__ import annotations

import math

import gmsh
import numpy as np
import pytest

from core.errors import InputError
from meshes import registry
from meshes.antiroll_bar import (
    ANTIROLL_POINTS,
    DEFAULTS,
    INTERFACES,
    build_antiroll_bar,
    centre_line,
    centre_line_points,
)
from meshes.checks import check_model, group_centroid, group_measure
from meshes.options import MeshOptions
from tests.meshes.roundoff import NODE, measure_bound
from tests.tolerances import EPS, gamma

R = DEFAULTS["diameter"] / 2
SIZE = DEFAULTS["diameter"] / 2  # the builder's default size
PATCH_POINTS = {"p1": 1, "p7": 7, "p14": 14, "p20": 20}
VARIANTS = [  # order 1: the volume is exact up to round-off (marked); order 2: a theory-level bound
    pytest.param(MeshOptions(), id="tet-p2"),
    pytest.param(MeshOptions(order=1), id="tet-p1", marks=pytest.mark.roundoff),
    pytest.param(MeshOptions(hex=True, order=1), id="hex-p1", marks=pytest.mark.roundoff),
    pytest.param(MeshOptions(hex=True, order=2), id="hex-p2"),
]


def _geom(line) -> float:
    """Round-off bound (m) of a point of the centre line's closed forms.

    meshes/antiroll_bar.py builds every point from the dimensions through corners, unit tangents, tangent
    lengths R tan(θ/2) and Rodrigues rotations: a chain of at most 32 flops on coordinates no larger than
    X (the largest distance of a segment end or arc centre from the origin, 0.66 m for the default bar),
    without cancellation (a unit tangent's conditioning X/|Δ| is undone when it is multiplied by a length
    <= |Δ|). Each computed point is therefore within γ_32·X (4.7e-15 m) of the exact one (Higham §3.1),
    on every processor; a misplaced station, a kink or an arc off its centre is 1e-6 m or more.
    """
    pts = [p for s in line.segments for p in (s.start, s.end) + ((s.centre,) if s.kind == "arc" else ())]
    return gamma(32) * float(max(np.linalg.norm(p) for p in pts))


GEOM = _geom(centre_line())
X_LINE = GEOM / gamma(32)


# -- the centre line ------------------------------------------------------------


@pytest.mark.roundoff
def test_twenty_points_mirror_symmetric_and_spatial():
    p = centre_line_points()
    assert p.shape == (20, 3)
    np.testing.assert_array_equal(p, ANTIROLL_POINTS)
    # points 1..10 are built as the mirror image (a sign flip, exact in IEEE arithmetic) of 20..11
    np.testing.assert_array_equal(p[:10], p[::-1][:10] * [1, -1, 1])
    # truly spatial: no plane holds the points; the best-fit plane (least
    # squares) misses some of them by more than a rod diameter
    centred = p - p.mean(axis=0)
    normal = np.linalg.svd(centred)[2][-1]
    assert np.abs(centred @ normal).max() > DEFAULTS["diameter"]
    # bushing seats 7 and 14 on the central section, bushing_spacing apart: y = (s/2)·7/7, two roundings
    # of a 0.36 m number (γ_2·0.36 = 1.6e-16 m); x and z are exact zeros
    half = DEFAULTS["bushing_spacing"] / 2
    np.testing.assert_allclose(p[6], [0, -half, 0], rtol=0, atol=gamma(2) * half)
    np.testing.assert_allclose(p[13], [0, half, 0], rtol=0, atol=gamma(2) * half)


def test_overall_shape_is_a_front_anti_roll_bar():
    line = centre_line()
    pts = np.array([s.at(t) for s in line.segments for t in np.linspace(0, s.length, 9)])
    width = pts[:, 1].max() - pts[:, 1].min() + DEFAULTS["diameter"]
    arm = pts[:, 0].max() - pts[:, 0].min()
    assert 1.0 <= width <= 1.2 and 0.25 <= arm <= 0.3, (width, arm)


@pytest.mark.roundoff
def test_segments_join_smoothly_with_realistic_bends():
    line = centre_line()
    segs = line.segments
    for a, b in zip(segs, segs[1:]):
        # two computations of the same point, each within GEOM of it (9.4e-15 m for both)
        np.testing.assert_allclose(a.end, b.start, rtol=0, atol=2 * GEOM)
        # tangent-continuous (G1): both tangents normalise the same corner-to-corner difference, so
        # they differ only by the normalisation's rounding, γ_8 each (3-term norm, sqrt, division)
        np.testing.assert_allclose(a.t_end, b.t_start, rtol=0, atol=2 * gamma(8))
    arcs = [s for s in segs if s.kind == "arc"]
    assert len(arcs) == 4
    for arc in arcs:
        assert 3 * DEFAULTS["diameter"] <= arc.radius <= 4 * DEFAULTS["diameter"]
        # at(t) − centre = rotate(start − centre), and start − centre is −R n up to the rounding of
        # centre = start + R n and of the additions and subtractions of centre (≤ 5 ε X in all, X the
        # coordinates' size: the cancellation X/R = 10); the unit normal, Rodrigues' rotation and the
        # norm add at most 32 flops relative to R: bound γ_32 + 5 ε X / R (1.8e-14 here)
        rel = gamma(32) + 5 * EPS * X_LINE / arc.radius
        for t in np.linspace(0, arc.length, 7):
            assert np.linalg.norm(arc.at(t) - arc.centre) == pytest.approx(arc.radius, rel=rel)
        np.testing.assert_allclose(arc.at(arc.length), arc.end, rtol=0, atol=2 * GEOM)
    assert line.length == sum(s.length for s in segs)  # the property is this sum, same order: bitwise


@pytest.mark.roundoff
def test_points_lie_on_the_centre_line():
    line = centre_line()
    dense = np.array([s.at(t) for s in line.segments for t in np.linspace(0, s.length, 2001)])
    # sampled every max(length)/2000 <= 0.34 mm of arc: a point on the line lies within half a spacing of
    # the nearest sample (chord <= arc), plus the two points' round-off: a station more than 0.17 mm
    # off the line fails (theory-level: the sampling's resolution, not round-off)
    spacing = max(s.length for s in line.segments) / 2000
    for k, point in enumerate(centre_line_points(), start=1):
        assert np.min(np.linalg.norm(dense - point, axis=1)) <= spacing / 2 + 2 * GEOM, k
    # end seats: point 1 and 20 lie seat_length/2 from the rod ends; the distance of two points of size
    # X_LINE, each within GEOM, is 0.02 m to 2 GEOM (4.7e-13 relative)
    d = DEFAULTS["seat_length"] / 2
    assert np.linalg.norm(ANTIROLL_POINTS[0] - line.segments[0].start) == pytest.approx(d, rel=2 * GEOM / d)
    assert np.linalg.norm(ANTIROLL_POINTS[19] - line.segments[-1].end) == pytest.approx(d, rel=2 * GEOM / d)


@pytest.mark.roundoff
def test_dimensions_change_the_points():
    dims = {"bushing_spacing": 0.6, "arm_length": 0.3}
    p = centre_line_points(**dims)
    assert p[13][1] == pytest.approx(0.3, abs=gamma(2) * 0.3)  # (s/2)·7/7: two roundings
    arm = np.array([0.3, 0.0, -DEFAULTS["arm_drop"]])  # corner of bend 2 to the rod end
    # seat_length/2 back from the rod end; the expected value is 6 flops on numbers <= 0.3 m (γ_8·0.3)
    expected = 0.3 - 0.02 * arm[0] / np.linalg.norm(arm)
    assert p[19][0] == pytest.approx(expected, abs=_geom(centre_line(**dims)) + gamma(8) * 0.3)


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
    angles = np.array(angles)
    # The whole rim, once (a segment missing or counted twice is off by 2π/len(angles), 0.79 rad here).
    # The exact angles between the computed vectors sum to 2π whatever the nodes' in-plane round-off
    # (they telescope; an out-of-plane error of ~NODE·X changes the sum at second order, (NODE·X/R)^2).
    # What remains is each angle's evaluation: cos from a dot and two norms to γ_10, through acos
    # (conditioning 1/sin α: |cot α|·γ_10 + ε α) and the sum of the angles (γ_n·2π).
    tol = float(np.sum(gamma(10) * np.abs(1 / np.tan(angles)) + EPS * angles)) + gamma(len(angles)) * 2 * math.pi
    assert abs(angles.sum() - 2 * math.pi) <= tol, (angles.sum() - 2 * math.pi, tol)
    return angles


def _closed_form_rel(line, alpha: np.ndarray) -> float:
    """Relative round-off of the order-1 closed forms below (section Σ sin α, lateral Σ sin(α/2)) against the mesh.

    α comes from the computed rim nodes (see _rim_angles): evaluation error δα ≤ |cot α| γ_10 + ε α, so
    sin α and sin(α/2) move relatively by |cot α| δα and |cot(α/2)| δα/2. The closed forms take the rim at
    radius R while the nodes sit within NODE·X of it (X the node coordinates' size): relative 2·NODE·X/R
    on the section area, 2·NODE·X/seat_length on a seat's length; the sums and products add γ_(n+16).
    """
    X = X_LINE + R
    da = gamma(10) * np.abs(1 / np.tan(alpha)) + EPS * alpha
    trig = float(np.max(np.abs(1 / np.tan(alpha)) * da + np.abs(1 / np.tan(alpha / 2)) * da / 2))
    nodes = 2 * NODE * X / R + 2 * NODE * X / DEFAULTS["seat_length"]
    return trig + nodes + gamma(len(alpha) + len(line.segments) + 16)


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
    # parabolic caps leave a^4/480 (0.08 %: a parabolic cap, 2/3 chord x sagitta,
    # falls short of its circular segment by r^2 a^5/960) plus at most the 1e-4 of
    # the mid-node projection discussed below; bends lose phi^2/6 of their
    # share at order 1. These bound the relative deficit:
    a, phi = alpha.max(), SIZE / min(s.radius for s in line.segments if s.kind == "arc")
    bound = (1 - math.sin(a) / a) + phi ** 2 / 6 if options.order == 1 else a ** 4 / 480 + 1e-4
    assert 0 < 1 - volume / exact < bound, (volume / exact, bound)
    # ... and the discrete closed form is met. At order 1 exactly (straight-sided cells): the bound is
    # the round-off of the mesh's sum (measure_bound: gmsh's rule table, each cell's det J with its
    # cancellation X/h, γ_n over the ~10^5 Gauss terms; ~1e-11) and of the closed form's angles
    # (_closed_form_rel, ~1e-12), while a layer too many or a wrong bend share is 1e-3 or more.
    # At order 2 to 1e-4: gmsh places the mid-nodes of the bends' swept edges by projection onto the
    # torus rather than at the parametric middle the closed form assumes (seen: 1.5e-5 for tetrahedra,
    # 1.1e-6 for hexahedra at the default size, shrinking like h^3; no closed form of this projection
    # effect is derived here). 1e-4 still separates the terms order 2 adds: the parabolic caps (10 % of
    # the section) and the parabolic bend paths (φ^2/6 = 3.6e-3 of the bends' 14 % share: 5e-4 of the volume).
    if options.order == 1:
        rtol = measure_bound(3, "steel").rel(volume) + _closed_form_rel(line, alpha)
    else:
        rtol = 1e-4
    assert volume == pytest.approx(_discrete_volume(line, alpha, options.order), rel=rtol)


@pytest.mark.parametrize("options", [pytest.param(MeshOptions(order=1), id="tet-p1"),
                                     pytest.param(MeshOptions(hex=True, order=2), id="hex-p2")])
@pytest.mark.roundoff
def test_patches_centred_on_their_points(session, options):
    build_antiroll_bar(options)
    line = centre_line()
    alpha = _rim_angles(line)
    for name, k in PATCH_POINTS.items():
        # Each seat's lateral surface is symmetric under a quarter turn about the
        # rod axis (four identical quarter arcs) and about its middle: its
        # centroid is the point up to round-off (the quadrature error of the curved
        # order-2 faces is as symmetric as the mesh and cancels). Bound: the mesh
        # integral's round-off (measure_bound, ~1e-12 m) plus the point's (GEOM);
        # a patch shifted by one cell layer would be off by 5 mm.
        bound = measure_bound(2, name)
        np.testing.assert_allclose(group_centroid(2, name), ANTIROLL_POINTS[k - 1], rtol=0,
                                   atol=bound.centroid + GEOM, err_msg=name)
        area = group_measure(2, name)
        seat = DEFAULTS["seat_length"]
        if options.order == 1:
            # the inscribed prism's lateral area: perimeter sum 2 r sin(a/2) times seat_length, exact for
            # flat faces up to the round-off of the mesh sum and of the closed form (~2e-12)
            rel = bound.rel(area) + _closed_form_rel(line, alpha)
            assert area == pytest.approx((2 * R * np.sin(alpha / 2)).sum() * seat, rel=rel), name
        else:
            # parabolic rim: a parabola through the ends and middle of an arc of angle a is shorter than
            # the arc by a^4/960 relative (expand ∫ sqrt(1 + y'^2): 2c + 4s^2/(3c) − 4s^4/(5c^3) with
            # chord 2c = 2r sin(a/2), sagitta s = r(1 − cos(a/2)): r(a − a^5/960)); 4.0e-4 for the
            # 8 segments of a = π/4 here. 1e-3 lies above it and far below the a^2/24 = 2.6e-2 by which
            # a straight-sided (order-1) rim would fall short.
            assert area == pytest.approx(2 * math.pi * R * seat, rel=1e-3), name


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
