"""The bar and the plate: checks pass, closed-form volumes and face centroids, size control."""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.errors import InputError
from meshes.checks import check_model, group_centroid, group_measure
from meshes.options import MeshOptions
from meshes.primitives import BAR_DEFAULTS, INTERFACES, PLATE_DEFAULTS, build_bar, build_plate
from tests.meshes.roundoff import measure_bound
from tests.tolerances import gamma

VARIANTS = [
    pytest.param(MeshOptions(), id="tet-p2"),
    pytest.param(MeshOptions(order=1), id="tet-p1"),
    pytest.param(MeshOptions(hex=True, order=1), id="hex-p1"),
    pytest.param(MeshOptions(hex=True, order=2), id="hex-p2"),
]
BUILDERS = [pytest.param(build_bar, BAR_DEFAULTS, id="bar"), pytest.param(build_plate, PLATE_DEFAULTS, id="plate")]

# A box is exactly representable at both orders: volumes and areas by Gauss quadrature of
# straight-sided cells are exact up to round-off, which tests/meshes/roundoff.measure_bound bounds from
# the mesh itself (gmsh's rule table, each cell's det J with its cancellation X/h, γ_n over the Gauss
# terms: 1e-13 to 1e-11 relative here). The closed forms L·w·h, w·h, w/2 ... are at most 2 roundings
# (γ_2). A missing cell layer or a face on the wrong side is 1e-3 off or more.
CLOSED_FORM = gamma(2)


def volume_rel(nominal: float) -> float:
    """Relative round-off bound of group_measure(3, 'steel') against the closed form ``nominal``."""
    return measure_bound(3, "steel").rel(nominal) + CLOSED_FORM


@pytest.mark.roundoff
@pytest.mark.parametrize("builder, defaults", BUILDERS)
@pytest.mark.parametrize("options", VARIANTS)
def test_default_box_passes_checks_with_exact_geometry(session, q, builder, defaults, options):
    builder(options)
    report = check_model(required_volumes=["steel"], required_surfaces=INTERFACES)
    assert report.cell_type == ("hexahedron" if options.hex else "tetrahedron")
    assert report.order == options.order
    assert q.cell_type_names() == {("Hexahedron " + ("27" if options.order == 2 else "8")) if options.hex
                                 else ("Tetrahedron " + ("10" if options.order == 2 else "4"))}
    L, w, h = defaults["length"], defaults["width"], defaults["height"]
    bound = measure_bound(3, "steel")
    assert group_measure(3, "steel") == pytest.approx(L * w * h, rel=bound.rel(L * w * h) + CLOSED_FORM)
    np.testing.assert_allclose(group_centroid(3, "steel"), [w / 2, h / 2, L / 2], rtol=0,
                               atol=bound.centroid + CLOSED_FORM * L)
    faces = {
        "end0": (w * h, [w / 2, h / 2, 0]), "end1": (w * h, [w / 2, h / 2, L]),
        "side_x0": (h * L, [0, h / 2, L / 2]), "side_x1": (h * L, [w, h / 2, L / 2]),
        "side_y0": (w * L, [w / 2, 0, L / 2]), "side_y1": (w * L, [w / 2, h, L / 2]),
    }
    for name, (area, centroid) in faces.items():
        bound = measure_bound(2, name)
        assert group_measure(2, name) == pytest.approx(area, rel=bound.rel(area) + CLOSED_FORM), name
        np.testing.assert_allclose(group_centroid(2, name), centroid, rtol=0, atol=bound.centroid + CLOSED_FORM * L,
                                   err_msg=name)


def test_default_bar_has_a_few_thousand_nodes_at_order_2(session):
    build_bar()
    report = check_model()
    assert 1000 < report.n_nodes < 5000, report.summary()


@pytest.mark.roundoff
@pytest.mark.parametrize("size", [0.05, 0.025])
def test_bar_hex_divisions_follow_size(session, q, size):
    # The 1 % frequency test: 0.05 x 0.05 x 2.5 m at --size 0.05 and 0.025.
    build_bar(MeshOptions(size=size, hex=True), length=2.5)
    n = math.ceil(0.05 / size - 1e-9)
    assert q.n_cells() == n * n * math.ceil(2.5 / size - 1e-9)
    assert group_measure(3, "steel") == pytest.approx(2.5 * 0.05 * 0.05, rel=volume_rel(2.5 * 0.05 * 0.05))


def test_bar_tet_size_controls_edge_length(session, q):
    # gmsh aims at edges of the requested size: the median edge over size was
    # 0.71 at 0.05 (one cell across the 0.05 section: face diagonals are
    # sqrt(2) longer, sides exactly 1), 1.12 at 0.025 and 1.08 at 0.0125; the
    # band [0.6, 1.4] says "size sets the edge length" without pinning gmsh's
    # algorithm. Every halving must add cells (a refinement study relies on it).
    counts = []
    for size in (0.05, 0.025, 0.0125):
        build_bar(MeshOptions(size=size, order=1), length=2.5)
        ratio = float(np.median(q.edge_lengths())) / size
        assert 0.6 < ratio < 1.4, (size, ratio)
        counts.append(q.n_cells())
    assert counts[0] < 1.5 * counts[0] < counts[1] < counts[2], counts


@pytest.mark.roundoff
def test_plate_hex_has_options_layers_through_thickness(session, q):
    build_plate(MeshOptions(hex=True, layers=3, order=1))
    assert q.n_cells() == 20 * 20 * 3  # default size: min(width, length) / 20
    assert group_measure(3, "steel") == pytest.approx(0.01, rel=volume_rel(0.01))  # 1 x 1 x 0.01 m


def test_material_names_the_volume(session):
    build_bar(material="aluminium")
    report = check_model(required_volumes=["aluminium"])
    assert list(report.volumes) == ["aluminium"]


@pytest.mark.parametrize("builder", [build_bar, build_plate])
@pytest.mark.parametrize("key, value, expected", [
    ("length", -1.0, "`length` = -1.0: must be a positive length"),
    ("width", 0.0, "`width` = 0.0: must be a positive length"),
    ("height", float("nan"), "`height` = nan"),
    ("material", "stainless steel", "`material` = 'stainless steel'"),
])
def test_bad_dimensions_are_named(session, builder, key, value, expected):
    with pytest.raises(InputError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        builder(**{key: value})
