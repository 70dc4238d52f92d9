"""check_model / check_msh_file: each bad mesh is built and its message asserted."""
from __future__ import annotations

import math

import gmsh
import numpy as np
import pytest

from core.errors import InputError, MeshError
from meshes.checks import MeshReport, check_model, check_msh_file
from meshes.gmsh_tools import add_physical, entities_in_box
from meshes.options import MeshOptions
from meshes.primitives import INTERFACES, build_bar
from tests.meshes.roundoff import QUALITY_EVAL
from tests.tolerances import EPS, gamma


def _half_unit(value: float) -> float:
    """Half a unit in the 6th significant digit: the resolution of a number printed with %.6g."""
    return 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - 5) if value else 0.0


def _discrete_cells(cells):
    """A mesh made by hand: [(gmsh element type, node coordinates (k, 3))], each cell its own nodes.

    Returns the volume entity; its physical volume is 'steel'.
    """
    vol = gmsh.model.addDiscreteEntity(3)
    tag = 1
    for etype, xyz in cells:
        xyz = np.asarray(xyz, dtype=float)
        nodes = list(range(tag, tag + len(xyz)))
        gmsh.model.mesh.addNodes(3, vol, nodes, xyz.reshape(-1).tolist())
        gmsh.model.mesh.addElementsByType(vol, etype, [], nodes)
        tag += len(xyz)
    add_physical(3, [vol], "steel")
    return vol


UNIT_TET = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
UNIT_HEX = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]


def _two_boxes():
    """Boxes [0,1]^3 and [1,2]x[0,1]^2 fragmented (conformal); returns (vol_a, vol_b, shared face)."""
    a = gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
    b = gmsh.model.occ.addBox(1, 0, 0, 1, 1, 1)
    gmsh.model.occ.fragment([(3, a)], [(3, b)])
    gmsh.model.occ.synchronize()
    shared = entities_in_box(2, (1, 0, 0), (1, 1, 1), 1e-6)
    assert len(shared) == 1
    return a, b, shared[0]


@pytest.mark.roundoff
def test_report_of_a_good_mesh(session):
    build_bar(MeshOptions(hex=True))
    report = check_model(required_volumes=["steel"], required_surfaces=INTERFACES)
    assert isinstance(report, MeshReport)
    assert (report.cell_type, report.order, report.n_cells) == ("hexahedron", 2, 2 * 2 * 40)
    assert report.n_nodes == 5 * 5 * 81  # 27-node hexahedra on a 2 x 2 x 40 grid
    assert report.volumes["steel"][1] == 160
    assert report.surfaces["end0"][1] == 4 and report.surfaces["side_x0"][1] == 80
    # an undistorted box grid: every scaled Jacobian is 1 up to its evaluation's round-off (QUALITY_EVAL,
    # 7e-15; H = 1); a sheared or tapered cell anywhere would score below 1 by its shear, 1e-3 or more
    assert report.worst_quality == pytest.approx(1.0, abs=QUALITY_EVAL)
    assert report.quality_measure == "scaled Jacobian"


def test_missing_group_lists_the_groups_present(session):
    build_bar()
    with pytest.raises(MeshError, match=r"lacks the physical surface\(s\) 'bore'.*present: end0, end1, side_x0"):
        check_model(required_surfaces=["end0", "bore"])
    with pytest.raises(MeshError, match=r"lacks the physical volume\(s\) 'aluminium'.*present: steel"):
        check_model(required_volumes=["aluminium"])


def test_empty_group(session):
    build_bar()
    empty = gmsh.model.addDiscreteEntity(2)  # a surface entity without elements
    add_physical(2, [empty], "pad")
    with pytest.raises(MeshError, match=r"physical surface\(s\) 'pad' hold no mesh elements"):
        check_model()


def test_no_3d_elements(session):
    gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
    gmsh.model.occ.synchronize()
    add_physical(3, [1], "steel")
    gmsh.model.mesh.generate(2)
    with pytest.raises(MeshError, match=r"no 3D elements \(element dimensions present: 0, 1, 2\)"):
        check_model()


def test_inverted_cell_reports_element_and_location(session):
    build_bar(MeshOptions(hex=True, order=1))
    # Move a node on the bar's axis (interior to the volume entity) 1 m sideways:
    # the cells around it turn inside out.
    tags, coords, _ = gmsh.model.mesh.getNodes(3, 1)
    xyz = coords.reshape(-1, 3)
    k = int(np.argmin(np.abs(xyz[:, 2] - 0.5)))
    gmsh.model.mesh.setNode(int(tags[k]), [xyz[k, 0] + 1.0, xyz[k, 1], xyz[k, 2]], [])
    with pytest.raises(MeshError, match=r"inverted cell: element \d+ has scaled Jacobian -[0-9.e-]+ at \(") as err:
        check_model()
    # the worst point is a corner at the moved node or a Gauss point of a cell next to it: within one
    # cell length (1/40 m) of z = 0.5, and x no further out than the moved node (1.025 m). The message
    # prints the point with %.6g, so the values read back carry up to half a unit in their 6th digit.
    text = str(err.value)
    x, y, z = (float(v) for v in text.split(" at (")[1].split(")")[0].split(","))
    assert abs(z - 0.5) <= 0.025 + _half_unit(z) and x <= 1.05 + _half_unit(x)


@pytest.mark.roundoff
def test_degenerate_cell(session):
    # A tetrahedron 1e-5 high over a unit base. Its Jacobian columns are the
    # edges from node 0: det 1e-5, norms 1, 1, |(0.3, 0.3, 1e-5)|, so the
    # scaled Jacobian is sqrt(2) 1e-5 / 0.3 sqrt(2) = 3.33e-5 (< 1e-3).
    _discrete_cells([(4, [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0.3, 0.3, 1e-5)])])
    with pytest.raises(MeshError, match=r"degenerate cell: element 1 has scaled Jacobian 3\.33e-05 at \(0, 0, 0\)"):
        check_model()
    # the same cell passes a threshold below its quality. The flat cell is ill-conditioned: H = √2/q =
    # 4.2e4 amplifies the rounding of J's columns (γ_4 each: gmsh's 4-term sums of coordinates <= 1 m)
    # and of the determinant: relative bound H (3 γ_4 + γ_6) + γ_16 (the norms and this test's own
    # expression) = 1.7e-10, while a wrong normalisation (the √2, a missing column) is 30 % or more off.
    expected = math.sqrt(2) * 1e-5 / math.hypot(0.3, 0.3, 1e-5)
    H = math.sqrt(2) / expected
    rel = H * (3 * gamma(4) + gamma(6)) + gamma(16)
    assert check_model(min_quality=1e-6).worst_quality == pytest.approx(expected, rel=rel)


@pytest.mark.roundoff
def test_regular_tetrahedron_scores_one(session):
    s = math.sqrt(8 / 9), math.sqrt(2 / 9), math.sqrt(2 / 3)
    # node order of gmsh's reference tetrahedron: positive orientation
    _discrete_cells([(4, [(0, 0, 1), (s[0], 0, -1 / 3), (-s[1], -s[2], -1 / 3), (-s[1], s[2], -1 / 3)])])
    # The corners are the regular tetrahedron's rounded to doubles (ε/2 relative each); q's sensitivity
    # to them, Σ_j |∂q/∂x_j| |x_j|, is 2 (by differentiation at this cell), so the rounded cell scores
    # 1 ± ε; the evaluation adds γ_32·H with H = √2 (QUALITY_EVAL). A tetrahedron normalised without
    # the √2 would score 0.71.
    assert check_model().worst_quality == pytest.approx(1.0, abs=EPS + math.sqrt(2) * QUALITY_EVAL)


def test_mixed_cell_types(session):
    shifted_tet = [(x + 2, y, z) for x, y, z in UNIT_TET]
    _discrete_cells([(5, UNIT_HEX), (4, shifted_tet)])
    with pytest.raises(MeshError, match=r"mixes cell types \(Hexahedron 8: 1, Tetrahedron 4: 1\)"):
        check_model()


def test_interface_patch_on_an_interior_face(session):
    a, b, shared = _two_boxes()
    add_physical(3, [a, b], "steel")
    add_physical(2, [shared], "bushing")
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
    gmsh.model.mesh.generate(3)
    n_faces = sum(len(t) for t in gmsh.model.mesh.getElements(2, shared)[1])
    with pytest.raises(MeshError, match=rf"'bushing': {n_faces} of {n_faces} faces are interior"):
        check_model()


def test_patch_that_is_no_face_of_any_cell(session):
    box = gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
    rect = gmsh.model.occ.addRectangle(2, 2, 2, 1, 1)  # a loose surface, away from the box
    gmsh.model.occ.synchronize()
    add_physical(3, [box], "steel")
    add_physical(2, [rect], "loose")
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
    gmsh.model.mesh.generate(3)
    with pytest.raises(MeshError, match=r"'loose': \d+ of \d+ faces are no face of any cell"):
        check_model()


def test_cells_outside_every_physical_volume(session):
    a, b, _ = _two_boxes()
    add_physical(3, [a], "steel")
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
    gmsh.model.mesh.generate(3)
    with pytest.raises(MeshError, match=r"\d+ of \d+ 3D elements lie in no physical volume"):
        check_model()


def test_bad_threshold(session):
    with pytest.raises(InputError, match=r"`min_quality` = 0"):
        check_model(min_quality=0)


def test_check_msh_file_round_trip(tmp_path):
    from meshes.session import gmsh_session

    path = tmp_path / "bar.msh"
    with gmsh_session(verbosity=0):
        build_bar(MeshOptions(order=1))
        built = check_model()
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(path))
    read = check_msh_file(path, required_volumes=["steel"], required_surfaces=INTERFACES)
    assert (read.n_nodes, read.n_cells, read.cell_type) == (built.n_nodes, built.n_cells, built.cell_type)
    assert read.surfaces == built.surfaces


def test_check_msh_file_missing(tmp_path):
    with pytest.raises(InputError, match=r"mesh file '.*nothing\.msh' does not exist"):
        check_msh_file(tmp_path / "nothing.msh")


def test_check_msh_file_not_a_mesh(tmp_path):
    path = tmp_path / "notes.msh"
    path.write_text("this is not a mesh\n")
    with pytest.raises(MeshError, match=r"mesh file '.*notes\.msh' (could not be read|holds no mesh elements)"):
        check_msh_file(path)
    other = tmp_path / "notes.txt"
    other.write_text("$MeshFormat\n")
    with pytest.raises(InputError, match=r"expected a gmsh \.msh file"):
        check_msh_file(other)
