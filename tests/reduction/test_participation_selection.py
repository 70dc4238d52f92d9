"""Model E named in a body file: `[modes] select = {by = "participation", ...}` (reduction/body_file.py).

The candidates are the free-free eigenmodes of a 0.4 x 0.08 x 0.05 m steel bar; the load state is the
bar clamped at its root with a y force at its tip (a case file beside the body file). The mesh is a
box of hexahedra, mirror-symmetric in x and in y, so by symmetry the static deformation has no
component along the modes that are odd in y or even in the bending plane's normal: x-bending,
torsion and axial modes have q_k = φ_kᵀMu_s = 0 and no share in the tip's motion. The selection must
keep exactly the y-bending modes (tip motion in u_y and φ_x only), which is the independent
reference here: it follows from the geometry, not from the selection code.
"""
from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from reduction.body_file import load_body_file
from reduction.reduce_body import reduce_body
from tests.bar_inputs import BAR, BAR_MESH
from tests.reference.conditioning import bar_kappa
from tests.tolerances import SAFETY, solve_bound

MESH = BAR_MESH
CASE = MESH + """
[[supports]]
interface = "root"
[[loads]]
interface = "tip"
force = [0.0, 100.0, 0.0]
[analysis]
type = "linear_static"
"""


def _body(tmp_path, select: str, eigen: int = 10, case: str = CASE):
    (tmp_path / "tipload.toml").write_text(case)
    path = tmp_path / "body.toml"
    path.write_text('title = "selection bar"\n' + MESH + f"[modes]\neigen = {eigen}\nselect = {select}\n")
    return str(path)


def test_the_selection_keeps_the_modes_the_symmetry_says(tmp_path):
    path = _body(tmp_path, '{by = "participation", count = 3, cases = ["tipload.toml"], points = ["tip"]}')
    r = reduce_body(load_body_file(path), MPI.COMM_WORLD)
    sel = r.modes.provenance["selection"]
    tip = r.model.interfaces["tip"]
    assert len(r.modes) == 3 and sel["kept"] == list(r.modes.generators)
    for v in r.modes.vectors:
        m = np.abs(tip.motion(v))
        # A kept mode moves the tip in u_y and φ_x only: the other components vanish by the mirror symmetry
        # up to the eigen solve's accuracy (residual tolerance 1e-10 on the pencil, enlarged by the gap to the
        # nearest mode of the other symmetry, ~2 here): 1e-8 of the mode's own motion bounds it.
        assert m[[0, 2, 4, 5]].max() <= 1e-8 * max(m[1], 0.4 * m[3]), m
    # The dropped eigenmodes are the others of the ten: each one's factor is round-off. A share is
    # |b φ_k q_k| / Σ_j |b φ_j q_j|; q_k = φ_kᵀ M u_s is zero by symmetry, and what is left comes from the
    # static solve's error (solve_bound(κ) of ‖u_s‖, κ of this bar in closed form) and the modes' own
    # symmetry error (1e-8 above): a y-bending mode's share is 0.1 or more.
    kappa = bar_kappa(E=210e9, nu=0.3, **BAR)
    bound = SAFETY * solve_bound(kappa) + 1e-8
    others = {g: f for g, f in sel["factors"].items() if f is not None and g not in sel["kept"]}
    assert len(others) == 7 and max(others.values()) <= bound, (others, bound)
    assert min(sel["factors"][g] for g in sel["kept"]) >= 0.1
    assert [d["generator"] for d in r.summary["dropped"]] == sorted(others, key=lambda g: int(g.split()[1]))
    assert any("participation selection (model E)" in s for s in r.summary["recipe_steps"])


def test_a_threshold_keeps_every_mode_with_a_share(tmp_path):
    """threshold = 0.05: the three y-bending modes of the ten carry 80, 19 and 13 % (factors above 0.1)."""
    path = _body(tmp_path, '{threshold = 0.05, cases = ["tipload.toml"], points = ["tip"]}')
    r = reduce_body(load_body_file(path), MPI.COMM_WORLD)
    assert len(r.modes) == 3
    assert all(abs(r.model.interfaces["tip"].motion(v)[1]) > 0 for v in r.modes.vectors)


@pytest.mark.parametrize("select, eigen, message", [
    ('{count = 3, threshold = 0.01, cases = ["tipload.toml"], points = ["tip"]}', 10, "either count"),
    ('{count = 11, cases = ["tipload.toml"], points = ["tip"]}', 10, "from 1 to modes.eigen = 10"),
    ('{threshold = 1.5, cases = ["tipload.toml"], points = ["tip"]}', 10, "below 1"),
    ('{count = 3, cases = ["missing.toml"], points = ["tip"]}', 10, "missing.toml"),
    ('{count = 3, cases = ["tipload.toml"], points = ["p20"]}', 10, "'p20', which is not an interface"),
    ('{count = 3, cases = [], points = ["tip"]}', 10, "give a list of case files"),
    ('{by = "energy", count = 3, cases = ["tipload.toml"], points = ["tip"]}', 10, "\"participation\""),
    ('{count = 3, cases = ["tipload.toml"], points = ["tip"], exclude = [1]}', 10, "unknown key 'exclude'"),
])
def test_bad_selections_are_named_before_any_work(tmp_path, select, eigen, message):
    path = _body(tmp_path, select, eigen=eigen)
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_body_file(path)


def test_a_case_whose_interfaces_differ_is_rejected(tmp_path):
    moved = CASE.replace('[interfaces.tip]\nsurface = "end1"', '[interfaces.tip]\nsurface = "end0"')
    path = _body(tmp_path, '{count = 3, cases = ["tipload.toml"], points = ["tip"]}', case=moved)
    with pytest.raises(InputError, match="applied to this body's interfaces by name"):
        load_body_file(path)


def test_a_case_without_supports_is_rejected(tmp_path):
    free = CASE.replace('[[supports]]\ninterface = "root"\n', "").replace('type = "linear_static"',
                                                                         'type = "transient"\ndt = 0.01\nt_end = 0.1')
    path = _body(tmp_path, '{count = 3, cases = ["tipload.toml"], points = ["tip"]}', case=free)
    with pytest.raises(InputError, match="has no \\[\\[supports\\]\\]"):
        load_body_file(path)
