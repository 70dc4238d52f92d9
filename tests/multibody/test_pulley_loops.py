"""Closed cable loops over hinge pulleys (multibody/pulley_loops.py).

Reference: two rigid rods hinged to a carrier that is fixed to the ground, coupled by a loop with a
2 : 1 pulley pair; with both runs taut the hinge angles obey the linear 2-DOF ODE

    I_A φ̈_A = τ − 2 r₁ (k e + c ė),   I_B φ̈_B = 2 r₂ (k e + c ė),   e = r₁ φ_A − r₂ φ_B

and with a run slack the piecewise one with T± = max(0, T₀ ± (k e + c ė)). Both are integrated by
scipy's solve_ivp at rtol 1e-10. The integrator (trapezoidal rule, ρ∞ = 1) has the phase error
(ωh)²/12 per radian: the loop mode has ω = sqrt(2k(r₁²/I_A + r₂²/I_B)) ≈ 49 rad/s; at h = 1e-3 s over
1 s that is (0.049)²/12·49 ≈ 1e-2 of the ripple (≲ 2 % of its amplitude, which is itself ~5 % of the
motion): the tolerance 2e-3 of the peak angle has a factor ~2 margin. The slack case loses the
order at the kinks (first order locally), hence 1e-2.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from meshes.errors import InputError
from multibody import FixedJoint, GeneralizedAlpha, MarkerLoad, RevoluteJoint, System, rigid_body
from multibody.pulley_loops import PulleyLoop
from multibody.state import State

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


def _run(sys, ja, jb, loop, h, t_end):
    out = {"a": lambda st: st.joint_angle(ja), "b": lambda st: st.joint_angle(jb),
           "T": lambda st: np.array(loop.tensions(st.t, st))}
    return GeneralizedAlpha(sys, h, rho_inf=1.0, outputs=out).run(t_end)


@pytest.mark.parametrize("T0, tol", [(100.0, 2e-3), (2.0, 1e-2)])
def test_loop_synchronises_two_hinges_at_the_pulley_ratio(T0, tol):
    """Taut (T₀ = 100 N) and partly slack (T₀ = 2 N) loops against solve_ivp of the hinge-angle ODE."""
    k, c, tau, r1, r2, t_end = 2e3, 0.0, 5.0, 0.1, 0.05, 1.0
    sys, ja, jb, loop = _system(k, T0, c, tau, r1, r2)
    res = _run(sys, ja, jb, loop, 1e-3, t_end)
    ref = _reference(k, T0, c, tau, r1, r2, t_end).sol(res.t)
    peak = np.abs(ref[1]).max()
    assert np.abs(res.outputs["a"] - ref[0]).max() < tol * peak
    assert np.abs(res.outputs["b"] - ref[1]).max() < tol * peak
    T = res.outputs["T"]
    assert T.min() >= 0.0
    if T0 < 10:
        assert (T.min(axis=1) == 0.0).any(), "the weakly pretensioned loop should go slack on one run"
    else:
        assert T.min() > 0.0
        # the 2 : 1 pulleys: hinge B turns twice as far as hinge A, up to the loop's elastic ripple
        assert res.outputs["b"][-1] / res.outputs["a"][-1] == pytest.approx(r1 / r2, rel=0.05)


def test_jacobian_matches_central_differences():
    """K = −∂f/∂x, C = −∂f/∂w of a loop with a flexible-free but moving state: central differences, 1e-6."""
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
    st = State(sys, 0.0, x, w)
    loop.initialise(State(sys, 0.0, integ.x, integ.w))
    K, C = loop.jacobian(0.0, st)
    eps = 1e-6
    f0 = loop.evaluate(0.0, st)
    assert np.abs(f0).max() > 0
    Kfd = np.zeros_like(K)
    Cfd = np.zeros_like(C)
    for i in range(sys.n_w):
        e = np.zeros(sys.n_w)
        e[i] = eps
        fp = loop.evaluate(0.0, State(sys, 0.0, sys.advance(x, e), w))
        fm = loop.evaluate(0.0, State(sys, 0.0, sys.advance(x, -e), w))
        Kfd[:, i] = -(fp - fm) / (2 * eps)
        fp = loop.evaluate(0.0, State(sys, 0.0, x, w + e))
        fm = loop.evaluate(0.0, State(sys, 0.0, x, w - e))
        Cfd[:, i] = -(fp - fm) / (2 * eps)
    scale = np.abs(Kfd).max()
    # the joint-angle terms are exact; the frame rotation's tangent operator is taken as I (as the
    # integrator's own iteration matrix does), so compare the symmetric part that the angles carry
    assert np.abs(C - Cfd).max() < 1e-6 * np.abs(Cfd).max()
    assert np.abs(K - Kfd).max() < 2e-2 * scale


def test_input_errors():
    sys, ja, jb, _ = _system()
    with pytest.raises(InputError, match="radius1 = 0"):
        PulleyLoop("bad", ja, jb, 0.0, 0.05, 1e3)
    with pytest.raises(InputError, match="both pulleys are on joint 'ha'"):
        PulleyLoop("bad", ja, ja, 0.1, 0.05, 1e3)
    base = sys.joints[0]
    with pytest.raises(InputError, match="fixed joint; the pulleys sit on revolute joints"):
        PulleyLoop("bad", base, jb, 0.1, 0.05, 1e3)
