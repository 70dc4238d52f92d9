"""`nomo plan`: effects decide the artifacts, content hashes change only with their inputs, the cache is seen."""
from __future__ import annotations

import json
import os
import shlex
import shutil

import pytest

from cli.main import main
from core.errors import InputError
from scenes.library import path_for
from scenes.plan import make_plan
from scenes.scene import load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def copy_scene(tmp_path, edit=lambda s: s):
    """The deployment scene and its body files copied to tmp_path (library/ and examples/bodies/)."""
    (tmp_path / "scenes" / "library").mkdir(parents=True)
    shutil.copytree(os.path.join(ROOT, "examples", "bodies"), tmp_path / "examples" / "bodies")
    dst = tmp_path / "scenes" / "library" / "deploy.toml"
    dst.write_text(edit(open(path_for("solar_array_deployment")).read()))
    return str(dst)


def plan_json(capsys, *argv) -> dict:
    assert main(["plan", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_geometric_stiffness_requested_only_with_the_effect(tmp_path, capsys):
    with_k = copy_scene(tmp_path / "a")
    without = copy_scene(tmp_path / "b", lambda s: s.replace('effects = ["flexibility", "geometric_stiffening"]',
                                                             'effects = ["flexibility"]'))
    a, b = plan_json(capsys, with_k), plan_json(capsys, without)
    for body in a["bodies"]:
        assert body["requests"]["geometric stiffness"]["requested"] is True
        assert body["overrides"]["options.geometric_stiffness"] is True
        assert body["requests"]["second-order terms"]["requested"] is False
    for body in b["bodies"]:
        assert body["requests"]["geometric stiffness"]["requested"] is False
        assert body["overrides"]["options.geometric_stiffness"] is False
    # the modal data differ, the meshes do not
    assert {x["modal_data"]["hash"] for x in a["bodies"]}.isdisjoint({x["modal_data"]["hash"] for x in b["bodies"]})
    assert [x["mesh"]["hash"] for x in a["bodies"]] == [x["mesh"]["hash"] for x in b["bodies"]]
    # the readable table says so too
    assert main(["plan", with_k]) == 0
    table = capsys.readouterr().out
    assert "geometric stiffness: requested (effect geometric_stiffening)" in table
    assert "cache: missing -> nomo reduce" in table
    assert main(["plan", without]) == 0
    assert "geometric stiffness: not requested" in capsys.readouterr().out


def test_a_changed_body_file_changes_only_its_bodies_hashes(tmp_path, capsys):
    scene = copy_scene(tmp_path)
    before = {x["body"]: x for x in plan_json(capsys, scene, "--variant", "yoke5frm_panel8")["bodies"]}
    yoke = tmp_path / "examples" / "bodies" / "yoke.toml"
    yoke.write_text(yoke.read_text().replace("eigen = 5", "eigen = 6"))
    after = {x["body"]: x for x in plan_json(capsys, scene, "--variant", "yoke5frm_panel8")["bodies"]}
    assert after["yoke"]["modal_data"]["hash"] != before["yoke"]["modal_data"]["hash"]
    assert after["yoke"]["mesh"]["hash"] == before["yoke"]["mesh"]["hash"]
    for k in range(1, 7):
        assert after[f"panel{k}"]["modal_data"]["hash"] == before[f"panel{k}"]["modal_data"]["hash"]
    # six panels from one body file and one mode set share one artifact
    assert len({after[f"panel{k}"]["modal_data"]["hash"] for k in range(1, 7)}) == 1


def test_variants_change_the_mode_set_hashes(tmp_path):
    s = load_scene(path_for("solar_array_deployment"))
    hashes = {v: {b.body: b.modal_data.hash for b in make_plan(s, v, str(tmp_path)).bodies} for v in s.variants}
    assert hashes["yoke15_panel8"]["panel1"] == hashes["yoke19_panel8"]["panel1"]
    assert hashes["yoke15_panel8"]["yoke"] != hashes["yoke19_panel8"]["yoke"]
    assert hashes["yoke5frm_panel8"]["yoke"] == hashes["yoke5frm_panel5frm"]["yoke"]
    assert hashes["yoke5frm_panel8"]["panel1"] != hashes["yoke5frm_panel5frm"]["panel1"]
    with pytest.raises(InputError, match="variant 'nope' is not defined"):
        make_plan(s, "nope")


def test_cache_hit(tmp_path, capsys):
    """An entry is a hit only when it opens and carries its content hash: an empty file of the right name is bad."""
    from reduction.modal_data import write_modal_data

    s = load_scene(path_for("solar_array_deployment"))
    cache = tmp_path / "cache"
    p = make_plan(s, None, str(cache))
    assert not any(b.modal_data.cached for b in p.bodies)
    cache.mkdir()
    entry = cache / f"{p.bodies[1].modal_data.hash}.h5"
    entry.write_bytes(b"")
    p_empty = make_plan(s, None, str(cache))
    assert not any(b.modal_data.cached for b in p_empty.bodies)
    assert "truncated or corrupt" in p_empty.bodies[1].modal_data.bad
    from tests.multibody.bodies import plate_data

    write_modal_data(str(entry), plate_data(), cache_key=p.bodies[1].modal_data.hash)
    p2 = make_plan(s, None, str(cache))
    assert [b.modal_data.cached for b in p2.bodies] == [False] + [True] * 6
    assert main(["plan", "solar_array_deployment", "--cache", str(cache)]) == 0
    out = capsys.readouterr().out
    assert "cache: hit" in out and "to compute: 1 modal data file(s)" in out


def test_the_reduce_command_asks_for_the_planned_body(tmp_path):
    """The printed `nomo reduce ... --set` arguments give the body file the plan hashed."""
    from core.input_checks import parse_overrides
    from reduction.body_file import load_body_file

    s = load_scene(path_for("solar_array_deployment"))
    for b in make_plan(s, "yoke5frm_panel5frm", str(tmp_path)).bodies[:2]:
        argv = shlex.split(b.modal_data.command)
        sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
        via_cli = load_body_file(os.path.join(os.getcwd(), argv[2]) if not os.path.isabs(argv[2]) else argv[2],
                                 parse_overrides(sets))
        planned = load_body_file(s.bodies[b.body].body_file, b.overrides)
        assert via_cli.recipe == planned.recipe
        # the BodyFile the plan carries (read once by the scene, the effects' flags set) is the one the
        # overrides give when the file is read again
        assert b.resolved == planned
        assert via_cli.geometric_stiffness is True and via_cli.second_order is False


def test_library_names_and_errors(capsys):
    assert main(["plan", "antiroll_bar_lc4"]) == 0
    assert "antiroll_bar_lc3_F.toml + recipe F" in capsys.readouterr().out
    assert main(["plan", "no_such_scene"]) == 2
    assert "neither a file nor a library scene" in capsys.readouterr().err
