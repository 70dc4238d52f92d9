"""The one-way rule of docs/architecture.md, checked on the import graph.

Every import of a project package is read from the source (module level and inside functions,
``import x`` and ``from x import y``), so an import hidden in a function cannot break the rule
unseen. A package may import only packages below it:

    core  <-  meshes  <-  reference  <-  reduction  <-  multibody  <-  scenes  <-  cli

and the bottom layer, ``core``, imports no project package and none of the heavy stack (it must
load where PETSc and DOLFINx are absent).
"""
from __future__ import annotations

import ast
import os

import pytest

from tests.conftest import ROOT

LAYERS = ["core", "meshes", "reference", "reduction", "multibody", "scenes", "cli"]
HEAVY = {"petsc4py", "slepc4py", "dolfinx", "ufl", "basix", "ffcx", "gmsh", "mpi4py", "h5py"}


def _imports(package: str):
    """(file, line, imported module) for every absolute import in a package's sources."""
    for folder, _, files in os.walk(os.path.join(ROOT, package)):
        for name in sorted(files):
            if not name.endswith(".py"):
                continue
            path = os.path.join(folder, name)
            with open(path, encoding="utf-8") as f:
                tree = ast.parse(f.read(), filename=path)
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    for alias in node.names:
                        yield os.path.relpath(path, ROOT), node.lineno, alias.name
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    yield os.path.relpath(path, ROOT), node.lineno, node.module


def test_the_layers_exist():
    for package in LAYERS:
        assert os.path.isfile(os.path.join(ROOT, package, "__init__.py")), package


@pytest.mark.parametrize("package", LAYERS)
def test_imports_point_down_only(package):
    rank = {p: i for i, p in enumerate(LAYERS)}
    upward = [f"{f}:{line} imports {mod}" for f, line, mod in _imports(package)
              if mod.split(".")[0] in rank and rank[mod.split(".")[0]] > rank[package]]
    assert not upward, f"{package} imports a layer above it (docs/architecture.md):\n" + "\n".join(upward)


def test_the_bottom_layer_needs_no_project_package_and_no_heavy_stack():
    bad = [f"{f}:{line} imports {mod}" for f, line, mod in _imports("core")
           if mod.split(".")[0] in set(LAYERS) - {"core"} | HEAVY]
    assert not bad, "core must import only the standard library and itself:\n" + "\n".join(bad)


def test_the_checker_sees_imports_inside_functions(tmp_path, monkeypatch):
    """The rule would be vacuous if function-level imports were missed: a planted one is found."""
    pkg = tmp_path / "core"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("def f():\n    from cli.main import main\n    return main\n")
    monkeypatch.setattr("tests.test_architecture.ROOT", str(tmp_path))
    found = [mod for _, _, mod in _imports("core")]
    assert found == ["cli.main"]


@pytest.mark.parametrize("package, banned", [("meshes", {"dolfinx", "ufl", "basix", "ffcx", "petsc4py", "slepc4py"}),
                                             ("multibody", {"dolfinx", "ufl", "basix", "ffcx"})])
def test_lower_stacks_stay_out(package, banned):
    """meshes knows gmsh only; multibody reads modal data files and never imports DOLFINx."""
    bad = [f"{f}:{line} imports {mod}" for f, line, mod in _imports(package) if mod.split(".")[0] in banned]
    assert not bad, "\n".join(bad)


ALGEBRA = os.path.join("reference", "algebra")
DOLFINX_STACK = {"dolfinx", "ufl", "basix", "ffcx"}


def _algebra_violations() -> list[str]:
    """Imports of reference/algebra of the DOLFINx stack or of a project module other than core and itself."""
    project = set(LAYERS) | {"tests", "bench", "examples", "mpi_runs"}
    bad = []
    for f, line, mod in _imports(ALGEBRA):
        top = mod.split(".")[0]
        if top in DOLFINX_STACK:
            bad.append(f"{f}:{line} imports {mod} (the DOLFINx stack)")
        elif top in project and top != "core" and not (mod == "reference.algebra"
                                                        or mod.startswith("reference.algebra.")):
            bad.append(f"{f}:{line} imports {mod} (of nomo only core and reference.algebra)")
    return bad


def test_the_algebra_layer_needs_no_dolfinx_and_no_other_reference_module():
    """reference/algebra is PETSc/SLEPc only: no DOLFINx stack, and of nomo only core and itself."""
    assert os.path.isfile(os.path.join(ROOT, ALGEBRA, "__init__.py"))
    bad = _algebra_violations()
    assert not bad, "reference/algebra must import only core, itself, PETSc/SLEPc and numpy:\n" + "\n".join(bad)


def test_the_algebra_check_sees_imports_inside_functions(tmp_path, monkeypatch):
    """Function-level imports of DOLFINx and of a DOLFINx module of reference, planted, are both reported."""
    pkg = tmp_path / "reference" / "algebra"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("from core.errors import InputError\nfrom reference.algebra.options import x\n"
                                     "def f():\n    import dolfinx.fem\n    from reference.model import build_model\n")
    monkeypatch.setattr("tests.test_architecture.ROOT", str(tmp_path))
    bad = _algebra_violations()
    assert len(bad) == 2 and "dolfinx.fem" in bad[0] and "reference.model" in bad[1], bad


def test_every_package_declares_its_public_names():
    missing = []
    for folder, _, files in os.walk(ROOT):
        rel = os.path.relpath(folder, ROOT)
        if rel.split(os.sep)[0] not in LAYERS or "__init__.py" not in files:
            continue
        with open(os.path.join(folder, "__init__.py"), encoding="utf-8") as f:
            names = [t.id for node in ast.parse(f.read()).body if isinstance(node, ast.Assign) for t in node.targets
                     if isinstance(t, ast.Name)]
        if "__all__" not in names:
            missing.append(rel)
    assert not missing, f"packages without __all__: {missing}"
