"""Every example and library input file parses and validates, and does so without the heavy stack.

Case files (examples/reference/), body files (examples/bodies/, bench/cases/, examples/exudyn/), scene files
(scenes/library/, examples/exudyn/) and study files (scenes/library/studies/) are read by the same parsers the commands use, in a fresh interpreter in which
importing PETSc, SLEPc, DOLFINx, UFL, basix or FFCx raises (gmsh, which checks mesh builder
parameters, is allowed): a user can check an input file on a machine (or a login node) that lacks
them, and a parser that grows such an import fails here. A file under bench/cases/ is a case file
if it has an [analysis] table, else a body file.
"""
from __future__ import annotations

import glob
import json
import os
import subprocess
import sys
import tomllib

from tests.conftest import ROOT, _env

HEAVY = ("petsc4py", "slepc4py", "dolfinx", "ufl", "basix", "ffcx")

_CHECK = r"""
import json, sys

class _Heavy:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {heavy!r}:
            raise ImportError(f"input parsing must not import {{name}}")
        return None

sys.meta_path.insert(0, _Heavy())
from reduction.body_file import load_body_file
from reference.case import load_case
from scenes.scene import load_scene
from scenes.study.schema import load_study

files = json.loads(sys.argv[1])
for path in files["cases"]:
    load_case(path)
for path in files["bodies"]:
    load_body_file(path)
for path in files["scenes"]:
    load_scene(path)
for path in files["studies"]:
    load_study(path)
print(json.dumps({{k: len(v) for k, v in files.items()}}))
"""


def _files() -> dict:
    def g(*patterns):
        return sorted(p for pat in patterns for p in glob.glob(os.path.join(ROOT, pat)))

    bench = g("bench/cases/*.toml")
    is_case = {p: tomllib.load(open(p, "rb")).get("analysis") is not None for p in bench}
    return {"cases": g("examples/reference/*.toml") + [p for p in bench if is_case[p]],
            "bodies": g("examples/bodies/*.toml", "examples/exudyn/soft_bar.toml") + [p for p in bench if not is_case[p]],
            "scenes": g("scenes/library/*.toml", "examples/exudyn/*_pendulum.toml"), "studies": g("scenes/library/studies/*.toml")}


def test_every_input_file_parses_without_petsc_or_dolfinx():
    files = _files()
    assert all(files.values()), files                       # the globs found files of every kind
    proc = subprocess.run([sys.executable, "-c", _CHECK.format(heavy=HEAVY), json.dumps(files)], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {k: len(v) for k, v in files.items()}
