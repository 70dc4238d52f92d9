"""CAD parts (meshes/cad.py): what `nomo info PART.step` lists, the units, the groups, the errors before work.

References are closed forms of the box the bar builder makes (areas, centroids) and the STEP unit label:
OpenCASCADE computes the areas and centroids of planar faces exactly up to its own geometric tolerance
(Precision::Confusion = 1e-7 m: the bounding box it reports is padded by that), so they are checked to
2e-7 m (a length, and for areas that length times the face's perimeter).
"""
from __future__ import annotations

import gmsh
import pytest

from core.errors import InputError, MeshError
from meshes.cad import cad_info, parse_groups, write_cad_mesh
from meshes.options import MeshOptions
from meshes.primitives import build_bar
from meshes.session import gmsh_session

W, H, L = 0.05, 0.04, 0.6       # the bar builder's box [0, W] x [0, H] x [0, L]
OCC_TOL = 2e-7                  # m, twice OpenCASCADE's Precision::Confusion


@pytest.fixture(scope="module")
def bar_step(tmp_path_factory):
    """The bar builder's box exported to STEP by gmsh, the model's numbers declared metres.

    gmsh writes STEP through OpenCASCADE, whose length unit is global to the process: without
    Geometry.OCCTargetUnit = "M" a model's numbers land in the file under a millimetre label.
    """
    path = tmp_path_factory.mktemp("cad") / "bar.step"
    with gmsh_session(verbosity=0):
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setString("Geometry.OCCTargetUnit", "M")
        build_bar(MeshOptions(size=0.02), length=L, width=W, height=H)
        gmsh.write(str(path))
    return str(path)


def _by_centroid(rows, point):
    return min(rows, key=lambda r: sum((a - b) ** 2 for a, b in zip(r["centroid_m"], point)))


def test_info_lists_the_faces_with_areas_and_centroids(bar_step):
    info = cad_info(bar_step)
    assert len(info["volumes"]) == 1 and len(info["surfaces"]) == 6
    assert len(info["curves"]) == 12 and len(info["points"]) == 8
    assert info["volumes"][0]["volume_m3"] == pytest.approx(W * H * L, abs=OCC_TOL * 2 * (W * H + H * L + W * L))
    faces = {"end0": ((W / 2, H / 2, 0), W * H), "end1": ((W / 2, H / 2, L), W * H),
             "side_x0": ((0, H / 2, L / 2), H * L), "side_y1": ((W / 2, H, L / 2), W * L)}
    ids = set()
    for (c, area) in faces.values():
        row = _by_centroid(info["surfaces"], c)
        assert row["centroid_m"] == pytest.approx(list(c), abs=OCC_TOL)
        assert row["area_m2"] == pytest.approx(area, abs=OCC_TOL * 2 * (W + H + L))
        assert row["volumes"] == [info["volumes"][0]["id"]]
        ids.add(row["id"])
    assert len(ids) == 4                 # four different faces
    corner = _by_centroid(info["points"], (W, H, L))
    assert corner["centroid_m"] == pytest.approx([W, H, L], abs=OCC_TOL)


def test_the_declared_unit_is_converted_to_metres_and_scale_applies_after(bar_step):
    # gmsh wrote the metres as millimetre numbers under a millimetre label; read back in metres
    assert "SI_UNIT(.MILLI.,.METRE.)" in open(bar_step).read()
    m, milli = cad_info(bar_step), cad_info(bar_step, scale=1e-3)
    assert m["bounding_box_m"][5] == pytest.approx(L, abs=OCC_TOL)
    # the same OpenCASCADE shape, scaled: equal to round-off relative to the size
    assert milli["volumes"][0]["volume_m3"] == pytest.approx(m["volumes"][0]["volume_m3"] * 1e-9, rel=1e-12)
    # the OpenCASCADE unit is set on every read (it is global to the process): a third read is as the first
    assert cad_info(bar_step)["volumes"] == m["volumes"]


def test_import_writes_named_surfaces_curves_and_points(bar_step, tmp_path):
    info = cad_info(bar_step)
    end0 = _by_centroid(info["surfaces"], (W / 2, H / 2, 0))["id"]
    edge = _by_centroid(info["curves"], (0, 0, L / 2))["id"]
    corner = _by_centroid(info["points"], (0, 0, 0))["id"]
    groups = parse_groups([f"root={end0}"]) + parse_groups([f"edge={edge}"], 1) + parse_groups([f"corner={corner}"], 0)
    out = tmp_path / "bar.msh"
    report = write_cad_mesh(bar_step, out, 0.02, 2, groups)
    assert report.cell_type == "tetrahedron" and report.order == 2
    assert set(report.volumes) == {"solid"} and set(report.surfaces) == {"root"}
    with gmsh_session(verbosity=0):
        gmsh.open(str(out))
        names = {(d, gmsh.model.getPhysicalName(d, t)) for d, t in gmsh.model.getPhysicalGroups()}
        assert names == {(3, "solid"), (2, "root"), (1, "edge"), (0, "corner")}
        # the curve group's nodes lie on the edge x = y = 0
        tag = next(t for d, t in gmsh.model.getPhysicalGroups() if d == 1)
        _, xyz = gmsh.model.mesh.getNodesForPhysicalGroup(1, tag)
        xyz = xyz.reshape(-1, 3)
        assert abs(xyz[:, :2]).max() <= OCC_TOL and xyz[:, 2].max() == pytest.approx(L, abs=OCC_TOL)


def test_errors_name_the_input_before_any_meshing(bar_step, tmp_path):
    out = tmp_path / "x.msh"
    with pytest.raises(InputError, match=r"group 'root': surface id\(s\) 99 do not exist .*surface ids: 1-6"):
        write_cad_mesh(bar_step, out, 0.02, 2, parse_groups(["root=99"]))
    with pytest.raises(InputError, match="curve id"):
        write_cad_mesh(bar_step, out, 0.02, 2, parse_groups(["e=77"], 1))
    with pytest.raises(InputError, match="give NAME=SURFACE_IDS"):
        parse_groups(["root"])
    with pytest.raises(InputError, match="whole numbers"):
        parse_groups(["root=a,b"])
    with pytest.raises(InputError, match="--scale"):
        cad_info(bar_step, scale=0.0)
    with pytest.raises(InputError, match="--size"):
        write_cad_mesh(bar_step, out, -1.0, 2, [])
    with pytest.raises(InputError, match="does not exist"):
        cad_info(str(tmp_path / "none.step"))
    with pytest.raises(InputError, match="expected one of"):
        cad_info(str(tmp_path / "part.stl"))
    assert not out.exists()


def test_a_file_without_solids_is_refused(tmp_path):
    path = tmp_path / "sheet.step"
    with gmsh_session(verbosity=0):
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.write(str(path))
    with pytest.raises(InputError, match=r"holds no solid volume \(1 surfaces only\)"):
        cad_info(str(path))
    with pytest.raises(InputError, match="no solid volume"):
        write_cad_mesh(str(path), tmp_path / "s.msh", 0.1)


def test_a_surface_mesh_is_refused_by_the_body_mesh_reader(tmp_path):
    from mpi4py import MPI

    from reference.body_mesh import read_msh

    path = tmp_path / "shell.msh"
    with gmsh_session(verbosity=0):
        s = gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(2, [s])
        gmsh.model.mesh.generate(2)
        gmsh.write(str(path))
    with pytest.raises(MeshError, match=r"holds only 2D elements .*solid \(3D\) elements"):
        read_msh(str(path), MPI.COMM_WORLD)
