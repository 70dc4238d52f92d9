"""Static studies with quasi-static modal variants (``scenes = [...]``): geometric stiffening against model B.

The bar of tests/bar_inputs.py (0.4 m steel, long axis z, 0.08 m in x, 0.05 m in y), its root held
in all six components of the patch's rigid fit, carries at its tip a tension P = 3e5 N along z and a
transverse force F = 1000 N in y. The reference is the case's nodal prestressed analysis (model B:
K + K_geo(σ_A), σ_A the linear stress of the same load); variant A is the linear nodal solution.
The tension stiffens the bar in bending: for an Euler–Bernoulli cantilever the tip deflection falls
by the factor 3(kL − tanh kL)/(kL)³ ≈ 1 − 2(kL)²/5 with (kL)² = P L²/(E I) = 0.27
(I = 0.08·0.05³/12 m⁴): about 10 %, far above every tolerance below.

Quasi-static variants run the scene bar_qs.toml (a fixed joint at the root, the tip force raised by
a smooth step over 50 ms, held to 80 ms, damped by β K with β = 1.2 ms: critical at 260 Hz, the
bar's first bending mode; every mode above creeps with a time constant of about β, so 30 ms of hold
is 25 of them) with 4 free-free eigenmodes and the static modes of the root's and tip's unit loads:
* "qs +gs" (geometric stiffening): its tip deflection and rotation must be B's to within 10 % of the
  prestress correction |B − A|. Why that bound: the linear solution lies in the span of the rigid
  motions and the static modes exactly (tests/scenes/test_study.py), so what the reduced model
  misses is only the part of the correction (B − A) outside that span; a Galerkin solution's error
  in a point value is of second order in the distance of the solution from the span, and that
  distance is at most the correction itself, |B − A|/|B| ≈ 0.1, so the error is ≲ 0.1² of |B|,
  i.e. 10 % of the correction. A model without the stiffening (or with the wrong sign) misses the
  whole correction (100 %), or doubles it.
* "qs" (no geometric stiffening): the floating frame still turns the dead tension with the body
  (the frame block of K_geo), so it stiffens part-way only: its deflection lies between A's and B's,
  further from B than "qs +gs" is — the effect is in the right direction and accounts for the rest.
The settle check: each run's residual motion over its last 10 ms is recorded and below 1e-4.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from scenes.study.run import run_study, settle_residual, variant_path
from scenes.study.schema import load_study
from tests.bar_inputs import BAR_MESH

P, F = 3.0e5, 1000.0
CASE = BAR_MESH + f"""
[[supports]]
interface = "root"
kind = "interface"
components = ["ux", "uy", "uz", "rx", "ry", "rz"]
[[loads]]
interface = "tip"
force = [0.0, {F}, {P}]
[analysis]
type = "prestressed"
"""
BODY = 'title = "study bar"\n' + BAR_MESH + '[modes]\neigen = 4\nfrm = ["root", "tip"]\nomega0 = 0.0\n'
SCENE = f"""
[scene]
title = "bar, tension and a transverse tip force, quasi-static"
t_end = 0.08
effects = ["flexibility", "structural_damping"]
[solver]
dt = 0.001
[output]
dt = 0.001
[bodies.bar]
kind = "flexible"
body = "body.toml"
set = {{"options.damping" = {{type = "rayleigh", alpha = 0.0, beta = 1.2e-3}}}}
[[joints]]
name = "root"
type = "fixed"
body1 = "ground"
body2 = "bar"
marker2 = "root"
[[forces]]
name = "tipload"
type = "point_force"
body = "bar"
marker = "tip"
force = [0.0, {F}, {P}]
time = {{type = "smooth_step", duration = 0.05}}
"""
STUDY = """
title = "bar: tension and a transverse tip force, the root held"
[reference]
cases = ["tension.toml"]
[outputs]
points = ["tip"]
settle = { window = 0.01, tolerance = 1e-4 }
[variants.A]
kind = "nodal"
analysis = "linear_static"
[variants.qs]
kind = "modal"
scenes = ["bar_qs.toml"]
set = { "options.geometric_stiffness" = true }
[variants."qs +gs"]
kind = "modal"
scenes = ["bar_qs.toml"]
set = { "options.geometric_stiffness" = true }
effects = ["flexibility", "structural_damping", "geometric_stiffening"]
"""


def _files(folder, study=STUDY, scene=SCENE):
    (folder / "tension.toml").write_text(CASE)
    (folder / "body.toml").write_text(BODY)
    (folder / "bar_qs.toml").write_text(scene)
    (folder / "study.toml").write_text(study)
    return str(folder / "study.toml")


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    folder = tmp_path_factory.mktemp("static-gs-study")
    out = folder / "out"
    summary = run_study(load_study(_files(folder)), str(out), comm=MPI.COMM_WORLD)
    return folder, out, summary


def _motion(out, name):
    with open(variant_path(str(out), name), encoding="utf-8") as f:
        return np.asarray(json.load(f)["cases"]["tension.toml"]["motions"]["tip"])


def test_geometric_stiffening_gives_model_b(studied):
    folder, out, summary = studied
    assert not summary["failed"], summary["failed"]
    B, A = _motion(out, "reference"), _motion(out, "A")
    gs, plain = _motion(out, "qs +gs"), _motion(out, "qs")
    # uy (index 1) and rx (index 3): the deflection and the rotation of the bending in y
    for k in (1, 3):
        correction = B[k] - A[k]
        assert abs(correction) > 0.05 * abs(B[k])          # the tension matters: ~10 % (the closed form above)
        assert abs(B[k]) < abs(A[k])                       # it stiffens
        assert abs(gs[k] - B[k]) <= 0.1 * abs(correction), (k, gs[k], B[k], A[k])
        # without the effect: between A and B (the frame turns the dead tension), further from B
        assert min(A[k], B[k]) < plain[k] < max(A[k], B[k]) or np.isclose(plain[k], A[k], rtol=1e-3)
        assert abs(plain[k] - B[k]) > 2 * abs(gs[k] - B[k])


def test_the_runs_settled_and_the_study_says_so(studied):
    folder, out, summary = studied
    with open(variant_path(str(out), "qs +gs"), encoding="utf-8") as f:
        stored = json.load(f)
    case = stored["cases"]["tension.toml"]
    assert case["settle"] < 1e-4 and stored["settle"]["tolerance"] == 1e-4
    # the stored end state and residual are those recomputed from the scene's own results.h5 (the same numbers
    # read twice: JSON keeps 17 digits, so they agree to the round-off of the norms)
    import h5py

    with h5py.File(out / "runs" / "qs_gs" / "tension" / "results.h5") as f:
        ts = f["t"][()]
        sim = np.column_stack([f[f"outputs/bar.tip.{q}"][()] for q in ("x", "y", "z", "rx", "ry", "rz")])
    assert ts[-1] == pytest.approx(0.08, abs=1e-9)
    assert np.array_equal(np.asarray(case["motions"]["tip"]), sim[-1])
    assert settle_residual(ts, {"tip": sim}, 0.01) == pytest.approx(case["settle"], rel=1e-9)
    text = (out / "table.md").read_text()
    assert "settled" in text and "qs +gs" in text


def test_settle_residual_closed_form():
    """u(t) = u∞ (1 − e^(−t/τ)): over the last w s the largest change from the end is e^(−(T−w)/τ) − e^(−T/τ)
    of u∞ (exactly, on a grid through T − w), relative to |u(T)| = 1 − e^(−T/τ)."""
    tau, T, w = 0.01, 0.08, 0.02
    t = np.linspace(0.0, T, 801)
    u = np.outer(1.0 - np.exp(-t / tau), [1.0, 2.0, 0.0, 0.1, 0.0, 0.0])
    expect = (np.exp(-(T - w) / tau) - np.exp(-T / tau)) / (1.0 - np.exp(-T / tau))
    assert settle_residual(t, {"p": u}, w) == pytest.approx(expect, rel=1e-9)


def test_bad_quasi_static_variants_are_named_before_any_work(tmp_path):
    """A load still rising in the settle window, a scenes list that does not match the cases and an unknown settle
    key are refused before any work, naming the key."""
    short = SCENE.replace("duration = 0.05", "duration = 0.075")
    with pytest.raises(InputError, match="not constant over the settle window"):
        load_study(_files(tmp_path, scene=short))
    with pytest.raises(InputError, match="one quasi-static scene file per reference case"):
        load_study(_files(tmp_path, study=STUDY.replace('scenes = ["bar_qs.toml"]\nset', 'scenes = []\nset', 1)))
    with pytest.raises(InputError, match="outputs.settle"):
        load_study(_files(tmp_path, study=STUDY.replace("window = 0.01", "width = 0.01")))


def test_a_load_ramp_needs_its_duration(tmp_path):
    """time = {type = "smooth_step"} without duration (or with a sine's keys) is named with the fix."""
    from scenes.simulate import load_scene_with

    _files(tmp_path)
    for bad in ('time = {type = "smooth_step"}', 'time = {type = "ramp", duration = 0.05, frequency_hz = 2.0}'):
        (tmp_path / "bad.toml").write_text(SCENE.replace('time = {type = "smooth_step", duration = 0.05}', bad))
        with pytest.raises(InputError, match="takes duration = s"):
            load_scene_with(str(tmp_path / "bad.toml"))
    with pytest.raises(InputError, match="time.duration"):
        (tmp_path / "bad.toml").write_text(SCENE.replace("duration = 0.05", "duration = -1.0"))
        load_scene_with(str(tmp_path / "bad.toml"))
