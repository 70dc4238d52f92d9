"""The soft bar pendulum in both codes from one exported file (docs/exudyn.md, examples/exudyn/).

`nomo reduce examples/exudyn/soft_bar.toml --exudyn` writes the npz; examples/exudyn/pendulum.py builds
the Exudyn body from it with Exudyn's documented interface (the recipe) and `nomo simulate
examples/exudyn/soft_bar_pendulum.toml` runs the same pendulum. Compared: the hinge angle history and
the tip interface's elastic deflection (body frame), for clamped-frame modes (the example) and Buckens
modes (the same body with `[frame] type = "buckens"`; slow).

Tolerances: the two codes integrate the same modal equations (the file's reduced matrices and
invariants) with generalised-α, ρ∞ = 0.9, at the same Δt = 5e-4 s, in different formulations (nomo:
rotations on the Lie group; Exudyn: Euler parameters with a constraint), so they differ by the time
discretisation error of either: second order in ωΔt, ≤ 0.09 for the highest mode kept (28.5 Hz), i.e.
~(ωΔt)²/12 ≈ 7e-4 of that mode's response and far less for the slow ones. The issue's bounds, 1 % of
the peak angle and 5 % of the peak deflection, lie above that, and below what each step of the recipe
corrects: Exudyn's gravity without the deformation's moment misses a first-order term in the modal
coordinates (Φ_tᵀMΨ is 0.78 of its Cauchy–Schwarz bound here, the file's frame coupling cosine), which
the last test shows is more than 5 % of the deflection.
"""
from __future__ import annotations

import json
import os
import shlex

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from tests.conftest import ROOT, run_nomo

pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="Exudyn runs serially")

BODY = os.path.join(ROOT, "examples", "exudyn", "soft_bar.toml")
SCENE = os.path.join(ROOT, "examples", "exudyn", "soft_bar_pendulum.toml")
CLAMPED = '[frame]\ntype = "clamped"\ninterface = "root"\n'
DT, T_END, GRAVITY = 5e-4, 0.5, (0.0, -9.81, 0.0)   # = the scene's solver.dt, t_end, gravity


def _recipe():
    pytest.importorskip("exudyn", reason="Exudyn is the optional `bench` extra: .venv/bin/pip install exudyn")
    import importlib.util

    spec = importlib.util.spec_from_file_location("exudyn_pendulum", os.path.join(ROOT, "examples", "exudyn",
                                                                                  "pendulum.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _both(tmp_path, buckens=False):
    """(nomo's t, angle rad, tip (k, 3) m; the npz path) for the example (with Buckens modes: a copy).

    One reduction: the plan's own `nomo reduce` command for the scene's modal data file, run with
    --exudyn, so `nomo simulate` reads (from its cache) the very file the npz was exported from.
    """
    scene = SCENE
    if buckens:
        text = open(BODY).read()
        assert CLAMPED in text
        (tmp_path / "soft_bar.toml").write_text(text.replace(CLAMPED, '[frame]\ntype = "buckens"\n'))
        scene = tmp_path / "soft_bar_pendulum.toml"
        scene.write_text(open(SCENE).read())
    cache, npz = tmp_path / "cache", tmp_path / "bar.npz"
    plan = json.loads(run_nomo(["plan", scene, "--cache", cache, "--json"]).stdout)
    command = shlex.split(plan["bodies"][0]["modal_data"]["command"])
    assert command[:2] == ["nomo", "reduce"], command
    os.makedirs(cache)
    run_nomo([*command[1:], "--exudyn", npz, "--quiet"])
    run_nomo(["simulate", scene, "-o", tmp_path / "out", "--cache", cache, "--no-plots", "--quiet"])
    with h5py.File(tmp_path / "out" / "results.h5") as h:
        t = h["t"][:]
        angle = np.radians(h["outputs/angle.hinge"][:])
        tip = np.stack([h[f"outputs/bar.tip.e{c}"][:] for c in "xyz"], axis=1)
    return t, angle, tip, str(npz)


def _errors(nomo, exu):
    t, angle, tip = nomo
    assert exu["t"].shape == t.shape and np.allclose(exu["t"], t, rtol=0, atol=1e-9)
    peak_u = np.linalg.norm(tip, axis=1).max()
    return (np.abs(exu["angle"] - angle).max() / np.abs(angle).max(),
            np.linalg.norm(exu["tip"] - tip, axis=1).max() / peak_u, peak_u)


@pytest.fixture(scope="module")
def clamped(tmp_path_factory):
    return _both(tmp_path_factory.mktemp("clamped"))


def _check(nomo, exu):
    angle = nomo[1]
    # released horizontally, the bar passes the bottom (90°) near the rigid rod's 0.483 s
    assert angle[-1] > np.radians(90.0)
    da, du, peak = _errors(nomo, exu)
    assert peak > 1e-4           # the bar bends: the deflection check is not a check of zeros
    assert da <= 0.01, da
    assert du <= 0.05, du


def test_exudyn_pendulum_from_the_export_matches_nomo_simulate(clamped):
    recipe = _recipe()
    t, angle, tip, npz = clamped
    _check((t, angle, tip), recipe.pendulum(npz, "root", "x", "tip", GRAVITY, DT, T_END))


@pytest.mark.slow
def test_exudyn_pendulum_with_buckens_modes(tmp_path):
    recipe = _recipe()
    t, angle, tip, npz = _both(tmp_path, buckens=True)
    _check((t, angle, tip), recipe.pendulum(npz, "root", "x", "tip", GRAVITY, DT, T_END))


def test_exudyn_gravity_without_the_deformation_moment_misses_the_deflection(clamped):
    """Why the recipe corrects Exudyn's gravity for clamped-frame modes: without it the deflection is off."""
    recipe = _recipe()
    t, angle, tip, npz = clamped
    exu = recipe.pendulum(npz, "root", "x", "tip", GRAVITY, DT, T_END, correct_gravity=False)
    _, du, _ = _errors((t, angle, tip), exu)
    assert du > 0.05, du
