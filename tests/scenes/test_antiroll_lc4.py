"""The anti-roll bar LC4 scene against the nodal transient reference of the same load case.

`nomo simulate antiroll_bar_lc4` (model F: 4 em + 12 frm of the free bar, a floating-frame body
held by three point joints on the interfaces' rigid fits, generalised-α) against
`nomo reference examples/reference/antiroll_bar_lc4.toml` (the full linear nodal model, the same
supports as interface constraints Bᵀu, Newmark): the history of the translation of point 20.
Both damp with the same C = β K (β = 3.183e-4 s), which the modal model reproduces exactly.

Linear range. The reference is linear; the multibody body's frame turns finitely. At the scene's
1000 N the bar twists by ~0.35 rad and the two differ by 25 % of the peak (docs/scenes.md), a
departure first order in the load (1 N: 0.02 %). The test therefore runs the scene at 0.01 N
(a copy of the library scene with only the amplitude changed; nonlinearity ~2.5e-4 %) and scales
it by 1000/0.01 to the reference's 1000 N.

Settings: both on the coarse mesh of the Table 2 tests (mesh.size = d = 19 mm, P2 tetrahedra; the
scene's body reduced on it with --body-set mesh.size), t_end = 0.5 s (the start transient and
the first load peak), the same step Δt = 0.5 ms for both integrators, outputs at every step.

What remains of the model difference in the linear range, as a fraction of the peak:

* the two schemes' time discretisation at the same step h. Generalised-α (ρ∞ = 0.9, the scene's
  default) and Newmark's average acceleration have the relative frequency errors −c (ωh)² with
  c = 0.08437 and 1/12 = 0.08333 (from their amplification matrices; GA's numerical damping,
  7e-5 (ωh)³, is negligible): Δc = 1.0e-3. The 1 Hz forced response is quasi-static and the same
  in both; the difference sits in the start transient. A sine load from rest excites each mode
  with Ω/ω of its static share, decaying as e^(−ζωt) with ζ = βω/2; the phase difference
  Δc (ωh)² ωt makes the two differ by at most (Ω/ω)·Δc (ωh)²·max_t ωt e^(−ζωt) = 2 Ω Δc h² / (e β)
  of the static share, the same for every mode: 3.8e-6 for h = 0.5 ms, Ω = 2π rad/s,
  β = 3.183e-4 s. At the driving point (z) the static shares are positive and add up to 1: 3.8e-6;
  x and y (cross responses, shares of both signs) are larger relative to their own smaller peaks.
* model F's truncation: with all 12 frm the static translation of p20 is reproduced to < 1e-5
  (the body file's notes, measured on an earlier geometry);
* the frame's finite rotation at 0.01 N: 25 % at 1000 N, first order in the load: 2.5e-6.

About 1.6e-5 for z in all; the tolerance 5e-5 is 3x that. Measured (Debian 12, 1 rank):
max |Δu| / max |u| = 5.5e-6 for z, 3.8e-6 for x, 1.1e-5 for y (each over its own peak), in line
with the estimate. The step matters: with the reference at 2 ms and the scene at 1 ms the
difference is 3.3e-3 (the Newmark period error (ωh)²/12 on the start transient, no longer
cancelled by the other scheme's); sampling the scene at 1 ms and interpolating adds 1e-4 by
itself. On the default mesh at the files' own equal step (1 ms, 2 s) it is 1.6e-5 (z).
The tolerance still separates every modelling mismatch found while setting this up (the undamped
scene against the 2 %-Rayleigh reference: 4.3e-2; the load's sign: 2; 1 N instead of 0.01 N,
i.e. the frame's finite rotation entering: 2e-4) and model F with 4 em + 3 frm instead of 12 frm
(~2e-2 statically, the body file's notes). Run time: ~17 s (reduction and scene ~5 s, reference
~12 s).
"""
from __future__ import annotations

import os

import numpy as np

from tests.conftest import ROOT, run_nomo, run_nomo_json
from tests.tolerances import gamma

SCENE = os.path.join(ROOT, "scenes", "library", "antiroll_bar_lc4.toml")
CASE = os.path.join(ROOT, "examples", "reference", "antiroll_bar_lc4.toml")
AMPLITUDE = 0.01            # N: the scene's test amplitude (the library scene has 1000 N)
REFERENCE_AMPLITUDE = 1000.0
DT = 5e-4                   # s: both integrators' step
T_END = 0.5                 # s
MESH_SIZE = 0.019           # m: the rod's diameter (the Table 2 tests' coarse mesh)
TOLERANCE = 5e-5            # peak-normalised max difference (estimate 1.6e-5 for z, see above)


def small_amplitude_scene(tmp_path) -> str:
    """The library scene with the load amplitude set to AMPLITUDE and the body file path made absolute."""
    text = open(SCENE).read()
    body_rel = '"../../examples/bodies/antiroll_bar_lc3_F.toml"'
    force = "force = [0.0, 0.0, 1000.0]"
    assert text.count(body_rel) == 1 and text.count(force) == 1, "the library scene changed: update this test"
    text = text.replace(body_rel, '"' + os.path.join(ROOT, "examples", "bodies", "antiroll_bar_lc3_F.toml") + '"')
    text = text.replace(force, f"force = [0.0, 0.0, {AMPLITUDE!r}]")
    path = tmp_path / "antiroll_bar_lc4_small.toml"
    path.write_text(text)
    return str(path)


def test_p20_history_matches_the_nodal_reference(tmp_path):
    import h5py

    scene = small_amplitude_scene(tmp_path)
    run_nomo(["simulate", scene, "-o", tmp_path / "sim", "--cache", tmp_path / "cache", "--set", f"t_end={T_END}",
              "--set", f"dt={DT}", "--set", f"output.dt={DT}", "--body-set", f"mesh.size={MESH_SIZE}", "--json"])
    ref = run_nomo_json(["reference", CASE, "-o", tmp_path / "ref.h5", "--set", f"mesh.size={MESH_SIZE}",
                         "--set", f"analysis.t_end={T_END}", "--set", f"analysis.dt={DT}",
                         "--set", "analysis.field_every=100000"])
    assert ref["factorizations"] == 1            # linear: one factorisation for the run

    with h5py.File(tmp_path / "sim" / "results.h5") as f:
        ts = f["t"][()]
        sim = np.column_stack([f[f"outputs/bar.p20.{c}"][()] for c in "xyz"]) * (REFERENCE_AMPLITUDE / AMPLITUDE)
        assert f["outputs/bar.p20.z"].attrs["unit"] == "m"
    with h5py.File(tmp_path / "ref.h5") as f:
        tr = f["steps/time"][()]
        nodal = f["interfaces/p20/u"][()]
    # both reach t_end on their grid: n·dt or n sums of dt, within γ_(n+2)·t_end (n = 1000 steps);
    # stopping a step early is 5e-4 s off
    grid = gamma(round(T_END / DT) + 2) * T_END
    assert abs(ts[-1] - T_END) <= grid and abs(tr[-1] - T_END) <= grid
    sim = np.column_stack([np.interp(tr, ts, sim[:, k]) for k in range(3)])   # same grid: exact where equal

    # the load peak is a quasi-static response of ~0.1 m (1 Hz, far below the 31 Hz first mode)
    peak = np.abs(nodal).max(axis=0)
    assert 0.05 < peak[2] < 0.2, peak
    rel = np.abs(sim - nodal).max(axis=0) / peak
    assert rel[2] < TOLERANCE, f"p20 z: max |difference| = {rel[2]:.3%} of the peak (measured 5.5e-4 %)"
    assert np.all(rel < TOLERANCE), f"p20 x, y, z: max |difference| / peak = {rel}"
