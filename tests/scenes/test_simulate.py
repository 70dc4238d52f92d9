"""`nomo simulate`: scene -> system -> run -> results.h5, outputs.csv, plots, summary.json.

References: a rigid rod on a hinge driven by a constant torque τ₀ (no gravity) turns by
φ = τ₀ t² / 2I; generalised-α with γ = ½ + α_f − α_m integrates a constant acceleration exactly, and
events are located to 1e-9 s (Event.time_tolerance), so the latch time √(2 I Δφ / τ₀) is met to that
plus the time the angle's Newton error (tol = 1e-10 rad) takes at the latch speed: 1.1e-9 s, checked
with SAFETY = 10 on it. A motor is a position-level constraint on the angle, enforced anew at every
step to the Newton tolerance: the angle follows its profile to tol (in rad), checked with SAFETY on it
(the tolerance bounds the remaining error through a contraction estimate). The deployment scene is run
for 1 s on a coarse mesh (the jump-out: springs against the cable loops, the motor holding the root).
"""
from __future__ import annotations

import csv
import json
import math
import os
import textwrap

import h5py
import numpy as np
import pytest

from tests.conftest import run_nomo, run_nomo_json
from tests.tolerances import SAFETY, gamma

MASS, L, TAU = 2.0, 1.0, 0.5
I_HINGE = MASS * L ** 2 / 12 + MASS * (L / 2) ** 2
TOL = 1e-10          # the rod scene's solver.tol (rad for the hinge angle)
EVENT_TIME_TOL = 1e-9  # s, multibody.events.Event.time_tolerance

ROD = f"""
[scene]
title = "rod"
t_end = 3.0
effects = []
gravity = [0.0, -9.81, 0.0]

[output]
dt = 0.01
quantities = ["hinge_angles", "latch_times", "joint_forces"]
markers = [{{marker = "rod.tip", quantities = ["x", "y", "rz"]}}]

[solver]
dt = 0.001
rho_inf = 0.9
tol = 1e-10

[bodies.rod]
kind = "rigid"
mass = {MASS}
com = [{L / 2}, 0.0, 0.0]
inertia = [1e-3, {MASS * L ** 2 / 12}, {MASS * L ** 2 / 12}]
markers = {{hinge = [0.0, 0.0, 0.0], tip = [{L}, 0.0, 0.0]}}

[[joints]]
name = "hinge"
type = "revolute"
body1 = "ground"
body2 = "rod"
marker2 = "hinge"
axis = [0.0, 0.0, 1.0]
"""

SPRING_AND_LATCH = f"""
[[forces]]
name = "spring"
type = "constant_torque"
joint = "hinge"
torque = {TAU}

[[forces]]
name = "lock"
type = "latch"
joint = "hinge"
angle_deg = 90.0
stiffness = 100.0
damping = 1.0
"""

MOTOR = """
[[forces]]
name = "motor"
type = "motor"
joint = "hinge"
start = 0.5
profile = {type = "smooth_step", duration = 1.0, angle_deg = 90.0}
"""


def _write(tmp_path, text, name="rod.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return str(p)


@pytest.mark.roundoff
def test_latch_time_outputs_and_files(tmp_path):
    scene = _write(tmp_path, ROD + SPRING_AND_LATCH)
    out = tmp_path / "run"
    s = run_nomo_json(["simulate", scene, "-o", out])
    t_latch = math.sqrt(2 * I_HINGE * (math.pi / 2) / TAU)
    # located to EVENT_TIME_TOL; the angle's Newton error TOL shifts the crossing by TOL / φ'(t_latch)
    omega_latch = TAU * t_latch / I_HINGE
    assert s["latch_times_s"]["hinge"] == pytest.approx(t_latch, abs=SAFETY * (EVENT_TIME_TOL + TOL / omega_latch))
    # the end of the grid, t0 + n·dt: dt's representation and the product, γ_2 relative
    assert s["t_end"] == pytest.approx(3.0, rel=gamma(2))
    assert set(s) >= {"final_joint_angles_deg", "latch_times_s", "peaks", "counters", "wall_s", "drift"}
    # 3000 steps of 1 ms; the event splits one of them (the step to the latch, then the rest of the grid step)
    assert 3000 <= s["counters"]["steps"] <= 3002 and s["counters"]["newton_iterations"] >= 3000
    assert s["peaks"]["angle.hinge"]["unit"] == "deg" and s["peaks"]["angle.hinge"]["value"] > 90.0
    assert [e["event"] for e in s["events"]] == ["latch lock"]
    # gravity is given but not listed in effects: it is not applied (the rod would otherwise swing in -y)
    files = {os.path.relpath(f, out) for f in s["files"]}
    assert files == {"results.h5", "outputs.csv", "summary.json", "plots/hinge_angles.png",
                     "plots/joint_forces.png", "plots/marker_rod_tip.png"}
    for f in s["files"]:
        assert os.path.getsize(f) > 0
    with h5py.File(out / "results.h5") as h:
        t = h["t"][:]
        phi = h["outputs/angle.hinge"][:]
        assert h["outputs/angle.hinge"].attrs["unit"] == "deg"
        before = t < t_latch - 0.01
        # exact for the constant acceleration up to the Newton error of the steps: 1e-7° is 17x one step's
        # TOL (5.7e-9°), not a worst-case sum over the 2000 steps (a step's velocity error, up to
        # γ/(β h)·TOL, could add up to ~2e-5°): it relies on the nearly linear iteration converging far
        # below TOL, as it does (1.8e-12° seen). Not derived as a bound.
        np.testing.assert_allclose(phi[before], np.degrees(TAU * t[before] ** 2 / (2 * I_HINGE)), atol=1e-7)
        # after: a damped oscillator about 90° + τ₀/k (the constant torque stays on), from 90° at
        # ω₀ = τ₀ t/I. The trapezoidal period error (ω₀h)²/12 = 1.25e-5 per rad of phase (ω₀ = 12.2 rad/s,
        # h = 1 ms; generalised-α's at ρ∞ = 0.9 is 1.2 % larger) grows over the θ = 11.7 rad to t_end
        # while the amplitude |v0/ω₀| (7.2°) decays as e^(−ζθ) (ζ = 0.061):
        # the error θ·1.25e-5·e^(−ζθ)·|v0/ω₀| is largest at t_end, 7.2e-5·|v0/ω₀|; bound 1e-4·|v0/ω₀|.
        # A wrong stiffness, damping or latch state is off by percents.
        k, c = 100.0, 1.0
        wn, zeta = math.sqrt(k / I_HINGE), c / (2 * math.sqrt(k * I_HINGE))
        wd = wn * math.sqrt(1 - zeta ** 2)
        a0, v0 = -TAU / k, TAU * t_latch / I_HINGE
        tau = t[t > t_latch] - t_latch
        ref = math.pi / 2 + TAU / k + np.exp(-zeta * wn * tau) * (
            a0 * np.cos(wd * tau) + (v0 + zeta * wn * a0) / wd * np.sin(wd * tau))
        assert np.abs(np.radians(phi[t > t_latch]) - ref).max() < 1e-4 * abs(v0 / wn)
        # the same phase error at t_end: 7.2e-5 · 7.2° = 5.2e-4°
        assert s["final_joint_angles_deg"]["hinge"] == pytest.approx(math.degrees(ref[-1]), abs=1e-3)
        tipx = h["outputs/rod.tip.x"][:]
        # the tip moves on the circle: x displacement L (cos φ − 1). The hinge angle, the tip's position
        # and its rotation are read from the same configuration, so they agree up to the hinge's
        # constraint residual (the run's drift) and the round-off of reading them (≤ 16 flops on
        # L = 1 m and angles ≤ π): 1.5e-14 m. A marker at the wrong point is centimetres off.
        read = s["drift"]["max_constraint"] + gamma(16) * L * (1 + math.pi)
        np.testing.assert_allclose(tipx, L * (np.cos(np.radians(phi)) - 1.0), rtol=0, atol=read)
        np.testing.assert_allclose(h["outputs/rod.tip.rz"][:], np.radians(phi), rtol=0, atol=read)
    with open(out / "outputs.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:2] == ["t [s]", "angle.hinge [deg]"]
    assert len(rows) == len(t) + 1
    assert json.loads((out / "summary.json").read_text())["latch_times_s"]["hinge"] == s["latch_times_s"]["hinge"]


@pytest.mark.roundoff
def test_gravity_only_when_listed_and_set_overrides(tmp_path):
    scene = _write(tmp_path, ROD)
    off = run_nomo_json(["simulate", scene, "-o", tmp_path / "off", "--set", "t_end=0.5", "--no-plots"])
    on = run_nomo_json(["simulate", scene, "-o", tmp_path / "on", "--set", "t_end=0.5", "--set",
                        'effects=["gravity"]', "--no-plots"])
    assert off["t_end"] == pytest.approx(0.5, rel=gamma(2)) and on["t_end"] == pytest.approx(0.5, rel=gamma(2))
    # no force acts: the rod stays at rest up to round-off, at most a rounding of the configuration (Newton
    # scale 1 rad) in each of the 500 steps: γ_500 rad = 6.4e-12°
    assert off["final_joint_angles_deg"]["hinge"] == pytest.approx(0.0, abs=math.degrees(gamma(500)))
    # compound pendulum released horizontally: φ(t) ≈ −(m g L/2) t² / 2I for small t; at 0.5 s the angle is
    # large, so only its sign and size are checked here (the integrator's pendulum tests do the accuracy)
    assert on["final_joint_angles_deg"]["hinge"] < -20.0
    assert not (tmp_path / "off" / "plots").exists()


def test_motor_drives_the_hinge_to_its_end_angle(tmp_path):
    scene = _write(tmp_path, ROD + MOTOR.replace("start = 0.5", "start = 7.0"))
    # array-of-tables elements are addressed by name: the motor's start back to 0.5 s
    s = run_nomo_json(["simulate", scene, "-o", tmp_path / "m", "--set", "t_end=2.0", "--set",
                       "forces.motor.start=0.5", "--no-plots"])
    # the motor constraint holds the angle to TOL (rad) at every step; SAFETY on it: 5.7e-8°, where a
    # profile late by one step is 0.1° off
    motor = math.degrees(SAFETY * TOL)
    assert s["final_joint_angles_deg"]["hinge"] == pytest.approx(90.0, abs=motor)
    with h5py.File(tmp_path / "m" / "results.h5") as h:
        t, phi = h["t"][:], h["outputs/angle.hinge"][:]
    hold = t <= 0.5
    assert np.abs(phi[hold]).max() < motor
    s_ = np.clip((t - 0.5) / 1.0, 0.0, 1.0)
    np.testing.assert_allclose(phi, 90.0 * (10 * s_ ** 3 - 15 * s_ ** 4 + 6 * s_ ** 5), rtol=0, atol=motor)


def test_input_errors_come_before_any_work(tmp_path):
    scene = _write(tmp_path, ROD)
    p = run_nomo(["simulate", scene, "-o", tmp_path / "x", "--set", "bogus=1"], check=False)
    assert p.returncode == 2
    assert "--set bogus=1: give a dotted key into the scene file" in p.stderr
    p = run_nomo(["simulate", scene, "-o", tmp_path / "x", "--set", "t_end=-1"], check=False)
    assert p.returncode == 2 and "scene.t_end = -1: must be positive" in p.stderr
    p = run_nomo(["simulate", scene, "-o", tmp_path / "no" / "such" / "dir"], check=False)
    assert p.returncode == 2 and "does not exist; create it first" in p.stderr
    p = run_nomo(["simulate", scene, "-o", tmp_path / "x", "--set", "solver.dt=0.003"], check=False)
    assert p.returncode == 2 and "is not a whole multiple of solver.dt" in p.stderr
    p = run_nomo(["simulate", scene, "-o", tmp_path / "x", "--set", "forces.nope.start=1"], check=False)
    assert p.returncode == 2 and "give forces.NAME.KEY with NAME one of the [[forces]] names" in p.stderr
    p = run_nomo(["simulate", scene, "--variant", "nope", "-o", tmp_path / "x"], check=False)
    assert p.returncode == 2 and "variant 'nope' is not defined" in p.stderr
    assert not (tmp_path / "x").exists()


def test_a_failed_run_leaves_no_output(tmp_path):
    """The hinge's ground point is where the marker starts; a second joint that cannot close fails the run."""
    bad = ROD + """
[ground.markers]
far = [0.0, 5.0, 0.0]

[[joints]]
name = "tie"
type = "spherical"
body1 = "ground"
marker1 = "far"
body2 = "rod"
marker2 = "tip"
"""
    scene = _write(tmp_path, bad)
    p = run_nomo(["simulate", scene, "-o", tmp_path / "fail"], check=False)
    assert p.returncode != 0
    assert "joint 'tie' is open by" in p.stderr
    assert not (tmp_path / "fail").exists()
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".nomo-tmp")]


def test_deployment_scene_jump_out(tmp_path):
    """1 s of the solar-array deployment on a coarse mesh: the springs start to open the panel hinges against
    the cable loops while the motor holds the root (the jump-out); nothing latches; loop tensions stay
    positive (pretension 300 N against the springs)."""
    s = run_nomo_json(["simulate", "solar_array_deployment", "-o", tmp_path / "dep", "--set", "t_end=1.0",
                       "--body-set", "mesh.size=0.3", "--cache", tmp_path / "cache", "--no-plots"])
    ang = s["final_joint_angles_deg"]
    assert set(ang) == {"root", "h1", "h2", "h3", "h4", "h5", "h6"}
    # the motor holds the root to the scene's solver.tol = 1e-8 rad, SAFETY on it (5.7e-6°); the jump-out
    # would turn it by degrees
    assert abs(ang["root"]) < math.degrees(SAFETY * 1e-8)
    # the outer hinges move first: each loop holds its inner neighbour back (measured at 1 s: h1 -0.05,
    # h2 0.13, h3 0.41, h4 0.79 deg, ...)
    panel = [ang[f"h{k}"] for k in range(1, 7)]
    assert all(abs(a) < 20.0 for a in panel) and panel[-1] > 0.5, ang
    assert all(b > a for a, b in zip(panel, panel[1:])), ang
    assert all(v is None for v in s["latch_times_s"].values())
    assert s["counters"]["rejected_steps"] == 0
    # joint residuals after Newton: configuration errors below tol = 1e-8 relative to the Newton scales
    # (the largest body size, the panel's 2.8 m diagonal with its brackets, for translations and modal
    # amplitudes; 1 rad for rotations, at lever arms up to that size) move a joint point by a few times
    # tol·2.8 m; SAFETY·tol·3 m = 3e-7 m covers it, where an open joint is millimetres
    assert s["drift"]["max_constraint"] < SAFETY * 1e-8 * 3.0
    cables = {k: v for k, v in s["peaks"].items() if k.startswith("cable.")}
    assert len(cables) == 12 and all(v["value"] > 0 for v in cables.values())
    assert {"panel6.centre.ex", "panel6.centre.ery"} <= set(s["peaks"])
    # the "stresses" output: a peak von Mises stress for every body, at a time of the run
    assert set(s["stress_peaks"]) == {"yoke"} | {f"panel{k}" for k in range(1, 7)}
    assert all(p["value_pa"] > 0 and 0 <= p["t"] <= 1.0 for p in s["stress_peaks"].values())
    # the cache: one yoke and one panel file (six panels share it); a rerun computes nothing, a variant that
    # changes only the yoke's mode set computes only the yoke's file
    cache = tmp_path / "cache"
    files = {f.name: f.stat().st_mtime_ns for f in cache.glob("*.h5")}
    assert len(files) == 2
    common = ["--set", "t_end=0.2", "--body-set", "mesh.size=0.3", "--cache", cache, "--no-plots"]
    run_nomo_json(["simulate", "solar_array_deployment", "-o", tmp_path / "again", *common])
    assert {f.name: f.stat().st_mtime_ns for f in cache.glob("*.h5")} == files
    v = run_nomo_json(["simulate", "solar_array_deployment", "-o", tmp_path / "v19", "--variant", "yoke19_panel8",
                       *common])
    after = {f.name: f.stat().st_mtime_ns for f in cache.glob("*.h5")}
    assert len(after) == 3 and all(after[k] == files[k] for k in files)
    assert v["variant"] == "yoke19_panel8"


def test_two_ranks_give_the_same_numbers(tmp_path):
    """Under mpirun -n 2 the reductions run on both ranks and the simulation on rank 0: same summary, one
    set of files, printed once."""
    scene = _write(tmp_path, ROD + SPRING_AND_LATCH)
    one = run_nomo_json(["simulate", scene, "-o", tmp_path / "r1", "--set", "t_end=2.5", "--no-plots"])
    two = run_nomo_json(["simulate", scene, "-o", tmp_path / "r2", "--set", "t_end=2.5", "--no-plots"], ranks=2)
    assert two["latch_times_s"] == one["latch_times_s"]
    assert two["final_joint_angles_deg"] == one["final_joint_angles_deg"]
    assert two["counters"] == one["counters"]
    assert sorted(os.listdir(tmp_path / "r2")) == ["outputs.csv", "results.h5", "summary.json"]
