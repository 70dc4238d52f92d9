"""Closed cable loops over hinge pulleys (multibody/pulley_loops.py).

Reference: two rigid rods hinged to a carrier that is fixed to the ground, coupled by a loop with a
2 : 1 pulley pair; with both runs taut the hinge angles obey the linear 2-DOF ODE

    I_A φ̈_A = τ − 2 r₁ (k e + c ė),   I_B φ̈_B = 2 r₂ (k e + c ė),   e = r₁ φ_A − r₂ φ_B

and with a run slack the piecewise one with T± = max(0, T₀ ± (k e + c ė)). Both are integrated by
scipy's solve_ivp at rtol 1e-10.

Error of the integrator (trapezoidal rule, ρ∞ = 1) against them: the torque τ, applied suddenly from
rest, turns both hinges at a constant mean acceleration (a quadratic in t, which the rule integrates
exactly) plus the ripple of the loop mode, e = e_s (1 − cos ωt) with e_s = r₁τ / (2k(r₁² + r₂²)) =
0.01 m and ω = sqrt(2k(r₁²/I_A + r₂²/I_B)) = 12.2 rad/s, whose hinge angles are a_A = 2k r₁ e_s / (I_A ω²)
= 0.08 rad and a_B = a_A r₂/r₁. The rule keeps the ripple's amplitude (linear, undamped) and delays its
phase by (ωh)²/12 per radian: over ωt = 12.2 rad at h = 1e-3 s that is 1.5e-4 rad of phase, 1.2e-5 rad
of angle, 4e-6 of the 3 rad peak (see _ripple_error). With one run slack (T₀ = 2 N: most of the run)
the loop stiffness halves: ω/√2 and twice the ripple, (1/√2)³·2 = 0.7 times that error; the slack
kinks cost an O(h³) local error per crossing, the order of a smooth step's. Both cases are held to
SAFETY times the taut estimate, 4e-5 of the peak; a wrong radius, stiffness or tension law changes the
angles by ≳ 1e-2 of it.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from core.errors import InputError
from multibody import FixedJoint, GeneralizedAlpha, MarkerLoad, RevoluteJoint, System, rigid_body
from multibody.pulley_loops import PulleyLoop
from multibody.state import State
from tests.multibody.bounds import central_difference_bound
from tests.tolerances import SAFETY

M, L = 1.0, 1.0
I_HINGE = M * L ** 2 / 3.0


def _rod(name):
    return rigid_body(name, M, (0.5 * L, 0.0, 0.0), np.diag([1e-4, M * L ** 2 / 12, M * L ** 2 / 12]),
                      markers={"hinge": (0.0, 0.0, 0.0)})


def _system(k=2e3, T0=100.0, c=0.0, torque=5.0, r1=0.1, r2=0.05):
    sys = System()
    carrier = sys.add_body(rigid_body("carrier", 1.0, (0.0, 1.0, 0.0), np.eye(3),
                                      markers={"a": (0.0, 0.0, 0.0), "b": (0.0, 2.0, 0.0)}))
    A, B = sys.add_body(_rod("A")), sys.add_body(_rod("B"))
    sys.set_initial(B, position=(0.0, 2.0, 0.0))
    sys.add_joint(FixedJoint("base", sys.ground.marker("o", (0.0, 0.0, 0.0)), carrier.marker("a")))
    ja = sys.add_joint(RevoluteJoint("ha", carrier.marker("a"), A.marker("hinge"), axis=(0, 0, 1)))
    jb = sys.add_joint(RevoluteJoint("hb", carrier.marker("b"), B.marker("hinge"), axis=(0, 0, 1)))
    loop = sys.add_force(PulleyLoop("loop", ja, jb, r1, r2, k, pretension=T0, damping=c))
    sys.add_force(MarkerLoad("drive", A.marker("hinge"), torque=(0.0, 0.0, torque)))
    return sys, ja, jb, loop


def _reference(k, T0, c, torque, r1, r2, t_end):
    def rhs(t, y):
        pa, pb, va, vb = y
        s = k * (r1 * pa - r2 * pb) + c * (r1 * va - r2 * vb)
        dT = max(0.0, T0 + s) - max(0.0, T0 - s)
        return [va, vb, (torque - r1 * dT) / I_HINGE, r2 * dT / I_HINGE]

    return solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, 0.0, 0.0], rtol=1e-10, atol=1e-12, dense_output=True,
                     max_step=1e-3)


def _ripple_error(k, tau, r1, r2, h, t_end):
    """(phase error (ωh)²/12·ωt) × (ripple of hinge A): the trapezoidal rule's error on the taut loop (rad)."""
    omega = np.sqrt(2 * k * (r1 ** 2 + r2 ** 2) / I_HINGE)
    e_s = r1 * tau / (2 * k * (r1 ** 2 + r2 ** 2))
    ripple_a = 2 * k * r1 * e_s / (I_HINGE * omega ** 2)
    return (omega * h) ** 2 / 12 * omega * t_end * ripple_a, e_s


def _run(sys, ja, jb, loop, h, t_end):
    out = {"a": lambda st: st.joint_angle(ja), "b": lambda st: st.joint_angle(jb),
           "T": lambda st: np.array(loop.tensions(st.t, st))}
    return GeneralizedAlpha(sys, h, rho_inf=1.0, outputs=out).run(t_end)


@pytest.mark.parametrize("T0", [100.0, 2.0])
def test_loop_synchronises_two_hinges_at_the_pulley_ratio(T0):
    """Taut (T₀ = 100 N) and partly slack (T₀ = 2 N) loops against solve_ivp of the hinge-angle ODE, within
    SAFETY times the trapezoidal rule's ripple phase error (module docstring)."""
    k, c, tau, r1, r2, t_end, h = 2e3, 0.0, 5.0, 0.1, 0.05, 1.0, 1e-3
    sys, ja, jb, loop = _system(k, T0, c, tau, r1, r2)
    res = _run(sys, ja, jb, loop, h, t_end)
    ref = _reference(k, T0, c, tau, r1, r2, t_end).sol(res.t)
    err, e_s = _ripple_error(k, tau, r1, r2, h, t_end)
    tol = SAFETY * err                                   # 1.2e-4 rad, 4e-5 of the 2.9 rad peak
    assert np.abs(res.outputs["a"] - ref[0]).max() < tol
    assert np.abs(res.outputs["b"] - ref[1]).max() < tol
    T = res.outputs["T"]
    assert T.min() >= 0.0
    if T0 < 10:
        assert (T.min(axis=1) == 0.0).any(), "the weakly pretensioned loop should go slack on one run"
    else:
        assert T.min() > 0.0
        # the 2 : 1 pulleys: hinge B turns twice as far as hinge A, up to the loop's stretch e = r₁φ_A − r₂φ_B =
        # e_s (1 − cos ωt) ∈ [0, 2e_s], whose amplitude the rule keeps (a linear undamped mode); Newton's
        # tolerance adds ~1e-11 m. A wrong radius (r₂φ_B off by 10 %) gives e ≈ 0.015 m per rad of φ_A.
        e = r1 * res.outputs["a"] - r2 * res.outputs["b"]
        assert e.min() >= -1e-9 and e.max() <= 2 * e_s + 1e-9, (e.min(), e.max(), 2 * e_s)
        assert e.max() > e_s                                             # the ripple is there


@pytest.mark.roundoff
def test_jacobian_matches_central_differences():
    """K = −∂f/∂x and C = −∂f/∂w of a loop against central differences.

    PulleyLoop.jacobian leaves out the turning of the hinge axes with the bodies, −(T₊ − T₋) ∂a/∂x (a the
    axis row r₁ z₁ᵀJr − r₂ z₂ᵀJr; ~(T₊ − T₋)·r₁ = 4 N·m/rad here, 1e-3 of K: the iteration matrix needs no
    more), and the x-dependence of the rates ḋ, ė in the damping term (c ∂(ḋ ± ė)/∂x, zero at rest). So K is
    checked at rest (w = 0) with the axis term added, taken from central differences of a at fixed tensions;
    C (f is linear in w: exact up to round-off) at the moving state. Each column is held to the
    differences' truncation and round-off bound (tests/multibody/bounds.py, ~1e-5 N/m against
    K's entries of 5 to 4000 N/m): the loop's torsional stiffness k r₂² = 5 N·m/rad is far above it."""
    sys, ja, jb, loop = _system(k=2e3, T0=30.0, c=5.0)
    sys.assemble()
    rng = np.random.default_rng(1)
    integ = GeneralizedAlpha(sys, 1e-3)
    integ.initialize()
    x = integ.x.copy()
    # turn the hinges a little so both runs carry different tensions (one close to slack)
    dx = np.zeros(sys.n_w)
    _, sa = sys.body_slices(sys.body("A"))
    dx[sa][5] = 0.1
    x = sys.advance(x, dx)
    w = rng.normal(size=sys.n_w) * 0.1
    w0 = np.zeros(sys.n_w)
    loop.initialise(State(sys, 0.0, integ.x, integ.w))
    st0 = State(sys, 0.0, x, w0)
    K, _ = loop.jacobian(0.0, st0)
    _, C = loop.jacobian(0.0, State(sys, 0.0, x, w))
    eps = 1e-6
    tp, tm = loop.tensions(0.0, st0)
    assert tp > tm > 0                                   # both runs taut, with different tensions
    assert np.abs(loop.evaluate(0.0, st0)).max() > 0
    # terms of the generalized force: the torques (T₊ − T₋) r and the pull T₊ + T₋ (marker Jacobians ≤ 1)
    f_scale = (tp + tm) * (1.0 + max(loop.r1, loop.r2))
    Kfd, Cfd, Ka = np.zeros_like(K), np.zeros_like(C), np.zeros_like(K)
    Kb, Cb = np.zeros(sys.n_w), np.zeros(sys.n_w)
    for i in range(sys.n_w):
        e = np.zeros(sys.n_w)
        e[i] = 1.0

        def fx(u, e=e):
            return loop.evaluate(0.0, State(sys, 0.0, sys.advance(x, u * e), w0))

        def fw(u, e=e):
            return loop.evaluate(0.0, State(sys, 0.0, x, w + u * e))

        def ax(u, e=e):
            return (tp - tm) * loop._axis_row(State(sys, 0.0, sys.advance(x, u * e), w0))

        Kfd[:, i] = -(fx(eps) - fx(-eps)) / (2 * eps)
        Cfd[:, i] = -(fw(eps) - fw(-eps)) / (2 * eps)
        Ka[:, i] = (ax(eps) - ax(-eps)) / (2 * eps)
        Kb[i] = central_difference_bound(fx, eps, f_scale) + central_difference_bound(ax, eps, f_scale)
        Cb[i] = central_difference_bound(fw, eps, f_scale)
    assert np.abs(Ka).max() > 1.0                       # the left-out term is there, and accounted for
    assert np.all(np.abs(C - Cfd) <= Cb), (np.abs(C - Cfd) / Cb).max()
    assert np.all(np.abs(K + Ka - Kfd) <= Kb), (np.abs(K + Ka - Kfd) / Kb).max()


def test_input_errors():
    sys, ja, jb, _ = _system()
    with pytest.raises(InputError, match="radius1 = 0"):
        PulleyLoop("bad", ja, jb, 0.0, 0.05, 1e3)
    with pytest.raises(InputError, match="both pulleys are on joint 'ha'"):
        PulleyLoop("bad", ja, ja, 0.1, 0.05, 1e3)
    base = sys.joints[0]
    with pytest.raises(InputError, match="fixed joint; the pulleys sit on revolute joints"):
        PulleyLoop("bad", base, jb, 0.1, 0.05, 1e3)
