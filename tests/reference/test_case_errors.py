"""Bad case files fail before any assembly with a message naming the input and the fix."""
from __future__ import annotations

import os
import tomllib

import pytest
from mpi4py import MPI

from core.errors import InputError
from reference.case import parse_case
from tests.conftest import run_nomo

BASE = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "reference", "cantilever_static.toml")


def raw():
    with open(BASE, "rb") as fh:
        return tomllib.load(fh)


def test_unknown_surface_is_named_with_the_surfaces_present(monkeypatch):
    from reference import model as model_mod

    r = raw()
    r["interfaces"]["tip"]["surface"] = "end9"
    case = parse_case(r, "case.toml")
    assembled = []
    monkeypatch.setattr(model_mod, "elastic_body", lambda *a, **k: assembled.append(1))
    with pytest.raises(InputError, match=r"interface 'tip' names surface 'end9'.*surfaces: end0, end1"):
        model_mod.build_model(case, MPI.COMM_WORLD)
    assert not assembled, "the surface check must come before any assembly"


@pytest.mark.parametrize("edit, match", [
    (lambda r: r["loads"][0].update(interface="nowhere"), r"loads\[0\] interface = 'nowhere' is not defined \(interfaces: root, tip\)"),
    (lambda r: r["supports"][0].update(interface="nowhere"), r"supports\[0\] interface = 'nowhere' is not defined"),
    (lambda r: r["materials"].update(steel="E=nan,nu=0.3,rho=7850"), r"\[materials\] steel: .*E = nan is not a finite number"),
    (lambda r: r["materials"].update(steel="E=-2e11,nu=0.3,rho=7850"), r"\[materials\] steel: .*must be positive"),
    (lambda r: r["analysis"].update(type="static"), r"type = 'static' is unknown \(types: linear_static"),
    (lambda r: r["loads"][0].update(force=[0, "x", 0]), r"loads\[0\].force .* 'x' is not a finite number"),
    (lambda r: r["loads"][0].update(time="__import__('os')"), r"only these functions are allowed"),
    (lambda r: r.update(mesh={"builder": "barr"}), r"builder = 'barr' is unknown"),
    (lambda r: r["mesh"].update(params={"lenght": 1.0}), r"lenght"),
    (lambda r: r.update(extra=1), r"unknown key 'extra' in the top level"),
    (lambda r: r["supports"][0].update(components=["rx"]), r"a Dirichlet support fixes displacements only"),
])
def test_bad_case_values(edit, match):
    r = raw()
    edit(r)
    with pytest.raises(InputError, match=match):
        parse_case(r, "case.toml")


def test_cli_reports_case_errors_and_writes_nothing(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(open(BASE).read().replace('interface = "tip"\nforce', 'interface = "tipp"\nforce'))
    proc = run_nomo(["reference", case, "-o", tmp_path / "out.h5"], check=False)
    assert proc.returncode == 2 and "'tipp' is not defined" in proc.stderr, proc.stderr
    assert not (tmp_path / "out.h5").exists()
