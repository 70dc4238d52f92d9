"""Stiffness-proportional damping of the nonlinear transient: objective (Kelvin–Voigt on Ė).

β K v with the reference stiffness K damps rigid rotation once a part has turned: the rigid
velocity ω × (X + u) of a part turned by θ has the linear strain rate sym(∇v) ~ ωθ. On the
anti-roll bar of load case 4 at 1000 N (a 1 Hz load, first mode 23 Hz) that dissipated half
the work of the load and held the bar at 30 mm when the load was zero. The nonlinear analysis
damps the Green–Lagrange strain rate Ė = sym(Fᵀ∇v) instead
(reference.hyperelastic.viscous_residual_form).

Independent references: K v (the linear analysis's damping) at u = 0; zero on a rigid velocity
at a finite rotation (exact kinematics); and the nonlinear static solution (its own Newton
path, no inertia, no damping) for a load applied slowly.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from mpi4py import MPI

from reference.analyses import nonlinear_static
from reference.analyses.transient.analysis import run
from reference.case import load_case
from reference.hyperelastic import ViscousOperator
from reference.model import build_model
from reference.prescribed_motion import rotation
from tests.conftest import ROOT

ELASTICA = os.path.join(ROOT, "examples", "reference", "elastica.toml")


@pytest.fixture(scope="module")
def elastica():
    return build_model(load_case(ELASTICA), MPI.COMM_WORLD)


def test_viscous_force_is_K_v_at_rest_and_zero_on_rigid_velocity(elastica):
    """At u = 0 the objective damping force is K v (to round-off: 1e-12 of ‖K v‖); at a rigid
    rotation by 1 rad its rigid velocity ω × R(X − p) gets none (round-off of the cancellation
    in Fᵀ∇v + ∇vᵀF: measured 1.2e-13, bound 1e-9 of ‖K v‖), while K v of that velocity is as
    large as K v of a unit axial stretch rate."""
    model = elastica
    op = ViscousOperator(model.eb, ())
    X = model.eb.owned_node_coordinates()
    p = X.mean(axis=0)
    rng = np.random.default_rng(1)
    u0 = model.K.createVecRight()
    v = model.K.createVecRight()
    v.setArray(rng.standard_normal(v.getLocalSize()))
    Kv = model.K.createVecLeft()
    from reference.elasticity import assemble_stiffness

    K = assemble_stiffness(model.eb, ())          # no supports: the same rows as the operator
    K.mult(v, Kv)
    f = op.force(u0, v)
    f.axpy(-1.0, Kv)
    assert f.norm() <= 1e-12 * Kv.norm()

    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    R = rotation(axis, 1.0)
    W = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    u = model.K.createVecRight()
    u.setArray(((X - p) @ (R - np.eye(3)).T).ravel())
    v.setArray(((X - p) @ (W @ R).T).ravel())            # d/dθ of R(θ)(X − p): ω × R(X − p), |ω| = 1
    K.mult(v, Kv)
    f = op.force(u, v)
    assert f.norm() <= 1e-9 * Kv.norm()
    # The reference K does damp it: its linear strain rate sym(W R) = sym(W (R − I)) is O(1) at
    # 1 rad, as that of a unit axial stretch rate (velocity (0, 0, z − p_z)); measured 1.2e-13.
    stretch = np.zeros_like(X)
    stretch[:, 2] = X[:, 2] - p[2]
    v.setArray(stretch.ravel())
    Ks = model.K.createVecLeft()
    K.mult(v, Ks)
    assert Kv.norm() > 0.1 * Ks.norm()
    K.destroy()


def test_slow_load_follows_the_nonlinear_static_solution(elastica):
    """The elastica (α = 2: tip rotation 0.78 rad) under its tip load applied smoothly over
    T = 2 s, λ(t) = t/T − sin(2πt/T)/(2π), with β = 7.6e-4 s (2 % at the cantilever's first
    mode, 8.4 Hz, period 0.12 s): at t = T the tip is at the nonlinear static solution of the
    same mesh. The differences the physics allows: the residual vibration of the smooth ramp
    (λ̈ jumps by 0 at t = T; its amplitude is ~ (2π/(ωT))² = 0.4 % of the deflection before the
    damping, which takes it down), and the viscous lag β·(rate) ~ β/T·O(1) = 4e-4. Bound: 1 %.
    Measured: 4e-6 off the static tip, damping 0.12 % of the work of the load. With β K v of the
    reference K (the analysis before) the tip was at uy = 0.229 m against 0.492 m (57 % off) and
    the damping took 62 % of the work."""
    static_case = load_case(ELASTICA)
    static = nonlinear_static.run(build_model(static_case, MPI.COMM_WORLD))
    tip_static = static.histories["tip"][-1, :3]
    T = 2.0
    case = load_case(ELASTICA, {"analysis": {"type": "transient", "dt": 0.01, "t_end": T, "nonlinear": True,
                                             "rayleigh": [0.0, 7.6e-4]},
                                "loads": [{"interface": "tip", "force": [0.0, 350.0, 0.0],
                                           "time": f"t/{T} - sin(2*pi*t/{T})/(2*pi)"}]})
    res = run(build_model(case, MPI.COMM_WORLD))
    tip = res.histories["tip"][-1, :3]
    assert tip_static[1] == pytest.approx(0.49346, rel=0.01)          # the elastica (Mattiasson)
    assert np.linalg.norm(tip - tip_static) < 0.01 * np.linalg.norm(tip_static)
    work = res.extra["external_work"][-1]
    assert res.extra["damping_dissipation"][-1] < 0.01 * work
    # the trapezoidal balance: kinetic + strain + dissipation = work (to the nonlinear rule's error)
    balance = (res.extra["kinetic_energy"][-1] + res.extra["strain_energy"][-1]
               + res.extra["damping_dissipation"][-1] - work)
    assert abs(balance) < 1e-3 * work
    assert math.isfinite(res.summary["newton_iterations_max"])
