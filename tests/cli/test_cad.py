"""The user's own part: docs/cad.md's command sequence, run as written, and a STEP round trip of a built-in body.

The round trip: the bar builder's box is written to STEP by gmsh, `nomo mesh import` meshes it at the
builder's element size, and `nomo reduce` of both gives the same free-free frequencies within the
issue's 0.5 %. Both meshes are the same box meshed by the same gmsh at the same size with P2
tetrahedra; what remains is the difference of two meshes of one geometry, a discretisation error well
below that of either mesh against the continuum (P2 at 2 cells across the section: ~1 % in bending).
"""
from __future__ import annotations

import json
import os
import re
import shlex
import shutil

import gmsh
import pytest

from meshes.options import MeshOptions
from meshes.primitives import build_bar
from meshes.session import gmsh_session
from tests.conftest import ROOT, run_nomo, run_nomo_json

DOC = os.path.join(ROOT, "docs", "cad.md")
EXAMPLE = os.path.join(ROOT, "examples", "cad")
SIZE = 0.025

BAR = """title = "bar {which}"
{materials}
[mesh]
{mesh}
[element]
degree = 2
[interfaces.end0]
[interfaces.end1]
[modes]
eigen = 8
"""


def _documented_commands() -> list[list[str]]:
    text = open(DOC).read()
    block = re.search(r"## The command sequence.*?```sh\n(.*?)```", text, re.S)
    assert block, "docs/cad.md has no ```sh block under 'The command sequence'"
    lines = [ln.strip() for ln in block.group(1).splitlines() if ln.strip()]
    assert all(ln.startswith("nomo ") for ln in lines), lines
    return [shlex.split(ln)[1:] for ln in lines]


def test_the_documented_step_to_scene_sequence_runs(tmp_path):
    for name in ("bracket.step", "bracket.toml", "bracket_scene.toml"):
        shutil.copy(os.path.join(EXAMPLE, name), tmp_path / name)
    commands = _documented_commands()
    assert [c[0] for c in commands] == ["info", "mesh", "info", "reduce", "simulate"]
    out = {}
    for cmd in commands:
        out[" ".join(cmd[:2])] = run_nomo(cmd, cwd=tmp_path).stdout
    # what step 1 of the doc says: surfaces 9 and 10 are the bores, 2π r t with t = 6 mm
    info = json.loads(run_nomo(["info", "bracket.step", "--json"], cwd=tmp_path).stdout)
    surfaces = {s["id"]: s for s in info["surfaces"]}
    for sid, r in ((9, 0.005), (10, 0.004)):
        # a cylinder's area from OpenCASCADE: to its tolerance 1e-7 m times the bore's perimeter (2 · 2π r)
        assert surfaces[sid]["area_m2"] == pytest.approx(2 * 3.141592653589793 * r * 0.006, abs=1e-7 * 8 * 3.1416 * r)
    assert (tmp_path / "bracket.msh").exists() and (tmp_path / "bracket.npz").exists()
    assert (tmp_path / "out" / "results.h5").exists()
    assert "final hinge angles" in out["simulate bracket_scene.toml"]


def test_a_body_file_naming_a_missing_surface_fails_before_assembly(tmp_path):
    for name in ("bracket.step", "bracket.toml"):
        shutil.copy(os.path.join(EXAMPLE, name), tmp_path / name)
    run_nomo(["mesh", "import", "bracket.step", "--size", "0.01", "--group", "bolt=9", "-o", "bracket.msh"],
             cwd=tmp_path)
    p = run_nomo(["reduce", "bracket.toml", "-o", "b.h5"], cwd=tmp_path, check=False)
    assert p.returncode == 2, p.stderr
    assert "interface 'pin' names surface 'pin', which the mesh does not have (surfaces: bolt)" in p.stderr, p.stderr
    p = run_nomo(["mesh", "import", "bracket.step", "--size", "0.01", "--group", "bolt=99", "-o", "x.msh"],
                 cwd=tmp_path, check=False)
    assert p.returncode == 2 and "surface id(s) 99 do not exist" in p.stderr and "surface ids: 1-10" in p.stderr
    assert not (tmp_path / "x.msh").exists()


def test_a_built_in_body_through_step_keeps_its_frequencies(tmp_path):
    step = tmp_path / "bar.step"
    with gmsh_session(verbosity=0):
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setString("Geometry.OCCTargetUnit", "M")   # the model is in m (the unit is process-global)
        build_bar(MeshOptions(size=SIZE))
        gmsh.write(str(step))
    info = json.loads(run_nomo(["info", step, "--json"]).stdout)
    ends = {}
    for s in info["surfaces"]:
        z = s["centroid_m"][2]
        if abs(z) < 1e-6:
            ends["end0"] = s["id"]
        elif abs(z - 1.0) < 1e-6:
            ends["end1"] = s["id"]
    assert set(ends) == {"end0", "end1"}, info["surfaces"]
    run_nomo(["mesh", "import", step, "--size", SIZE, "--group", f"end0={ends['end0']}",
              "--group", f"end1={ends['end1']}", "-o", tmp_path / "bar.msh"])
    (tmp_path / "builder.toml").write_text(BAR.format(which="builder", materials="",
                                                      mesh=f'builder = "bar"\nsize = {SIZE}'))
    (tmp_path / "step.toml").write_text(BAR.format(which="from STEP", materials='[materials]\nsolid = "steel"',
                                                   mesh='file = "bar.msh"'))
    a = run_nomo_json(["reduce", tmp_path / "builder.toml", "-o", tmp_path / "a.h5", "--quiet"])
    b = run_nomo_json(["reduce", tmp_path / "step.toml", "-o", tmp_path / "b.h5", "--quiet"])
    fa = [f["frequency_hz"] for f in a["frequencies_hz"]]
    fb = [f["frequency_hz"] for f in b["frequencies_hz"]]
    assert len(fa) == len(fb) == 8
    assert a["mass_kg"] == pytest.approx(b["mass_kg"], rel=1e-9)    # one box: its volume to round-off
    for x, y in zip(fb, fa):
        assert x == pytest.approx(y, rel=5e-3)
