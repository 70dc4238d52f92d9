"""The builder registry: parameter parsing and validation before gmsh work, atomic writes."""
from __future__ import annotations

import os

import gmsh
import pytest

from core.errors import InputError
from meshes import registry
from meshes.checks import check_msh_file
from meshes.options import MeshOptions
from meshes.primitives import INTERFACES


def test_builders_are_listed():
    assert set(registry.BUILDERS) == {"bar", "plate", "panel", "yoke", "antiroll_bar"}
    assert registry.BUILDERS["bar"].interfaces == INTERFACES
    assert registry.BUILDERS["bar"].defaults == {"length": 1.0, "width": 0.05, "height": 0.05, "material": "steel"}
    assert registry.BUILDERS["plate"].defaults["height"] == 0.01


def test_parse_sets():
    assert registry.parse_sets(["length=2.5", "width = 5e-2", "material=aluminium"]) == {
        "length": 2.5, "width": 0.05, "material": "aluminium"}
    assert registry.parse_sets([]) == {} and registry.parse_sets(None) == {}


@pytest.mark.parametrize("items, message", [
    (["length"], r"--set 'length': expected key=value"),
    (["=2"], r"--set '=2': expected key=value"),
    (["length="], r"--set 'length=': expected key=value"),
    (["length=1", "length=2"], r"`length` is given twice"),
    (["length=inf"], r"'inf' is not a finite number"),
])
def test_parse_sets_errors(items, message):
    with pytest.raises(InputError, match=message):
        registry.parse_sets(items)


def test_unknown_builder_lists_names():
    with pytest.raises(InputError, match=r"mesh builder 'beam' is unknown; choose one of: bar, plate, panel, yoke, antiroll_bar"):
        registry.validate("beam", {})


def test_unknown_parameter_lists_dimensions():
    with pytest.raises(InputError, match=r"'bar' has no dimension `lenght`; its dimensions are: length \(default 1\.0\), width"):
        registry.validate("bar", {"lenght": 2.5})


def test_wrong_types():
    with pytest.raises(InputError, match=r"`length` = 'long': must be a number \(default 1\.0\)"):
        registry.validate("bar", registry.parse_sets(["length=long"]))
    with pytest.raises(InputError, match=r"`material` = 2\.0: must be a name"):
        registry.validate("bar", registry.parse_sets(["material=2"]))
    assert registry.validate("bar", {"length": 2}) == {"length": 2.0}


def test_validation_happens_before_any_gmsh_work(monkeypatch):
    def no_gmsh(*args, **kwargs):
        raise AssertionError("gmsh was started before the parameters were validated")

    monkeypatch.setattr(gmsh, "initialize", no_gmsh)
    with pytest.raises(InputError, match="no dimension `thickness`"):
        registry.write_mesh("bar", MeshOptions(), {"thickness": 0.1}, "out.msh")


def test_write_mesh_writes_a_checked_msh_41(tmp_path):
    path = tmp_path / "bar.msh"
    report = registry.write_mesh("bar", MeshOptions(size=0.05), registry.parse_sets(["length=2.5"]), path)
    assert path.read_text().startswith("$MeshFormat\n4.1 ")
    assert report.cell_type == "tetrahedron" and set(report.surfaces) == set(INTERFACES)
    again = check_msh_file(path, required_volumes=["steel"], required_surfaces=INTERFACES)
    assert (again.n_nodes, again.n_cells, again.surfaces) == (report.n_nodes, report.n_cells, report.surfaces)
    assert os.listdir(tmp_path) == ["bar.msh"]  # no temporary file left


def test_failing_build_leaves_no_file(tmp_path):
    path = tmp_path / "bar.msh"
    with pytest.raises(InputError, match=r"`length` = -1\.0: must be a positive length"):
        registry.write_mesh("bar", MeshOptions(), {"length": -1.0}, path)
    assert os.listdir(tmp_path) == []


def test_failure_after_writing_removes_the_temporary_file(tmp_path, monkeypatch):
    path = tmp_path / "bar.msh"
    path.write_text("old")

    def broken_replace(src, dst):
        assert os.path.exists(src)  # the complete temporary file exists at this point
        raise OSError("disk full")

    monkeypatch.setattr(registry.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        registry.write_mesh("bar", MeshOptions(order=1), {}, path)
    assert os.listdir(tmp_path) == ["bar.msh"] and path.read_text() == "old"


def test_output_path_errors(tmp_path):
    with pytest.raises(InputError, match=r"must end in \.msh"):
        registry.write_mesh("bar", MeshOptions(), {}, tmp_path / "bar.vtk")
    with pytest.raises(InputError, match=r"folder '.*nowhere' does not exist"):
        registry.write_mesh("bar", MeshOptions(), {}, tmp_path / "nowhere" / "bar.msh")


def test_build_inside_a_session_and_describe(session):
    registry.build("plate", MeshOptions(hex=True, order=1), {"height": 0.02})
    assert gmsh.model.getPhysicalName(3, 1) == "steel"
    text = registry.describe("bar")
    assert "length = 1.0" in text and "end0, end1" in text
    assert registry.default_options("bar") == MeshOptions()
