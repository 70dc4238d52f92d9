"""Closed cable loops over hinge pulleys: the synchronisation loops of deployable arrays.

A loop couples two revolute joints that share a body (the carrier). Each joint
has a pulley, concentric with the hinge and fixed to the body on the far side
from the carrier; the cable is clamped to both pulleys and runs along the
carrier in two runs (the upper and the lower strand), both pretensioned. When
the two hinges turn by Δφ₁, Δφ₂ from their assembled angles, one run is
stretched and the other shortened by

    e = r₁ Δφ₁ − r₂ Δφ₂                     (m; radii r₁, r₂)

and both change in length with the distance d of the pulleys (the carrier's
deformation), so the run tensions are, each pull-only (slack when it would
push),

    T₊ = max(0, T₀ + k (Δd + e) + c (ḋ + ė)),   T₋ = max(0, T₀ + k (Δd − e) + c (ḋ − ė))

with T₀ the pretension, k the axial stiffness of a run (N/m), c its damping
(N·s/m). The loop keeps r₁ φ₁ = r₂ φ₂ (a 2 : 1 pulley pair makes the second
hinge turn twice as fast: the yoke root against the first panel hinge). It
applies the torques −(T₊ − T₋) r₁ about hinge 1 and +(T₊ − T₋) r₂ about
hinge 2 (each on the joint's side 2, reaction on side 1), and the runs pull
the two pulleys towards each other with T₊ + T₋ along the line between the
pulley-side markers (the load the carrier takes in compression through its
brackets; geometric stiffening reads it). Rigid pulleys on the hinge axes:
the runs' wrap changes exactly with the hinge angles; their free length with
the distance of the pulleys.

Signs: joint angles are measured as multibody.state.State.joint_angle (side
2 about the axis of side 1); give each hinge's axis so that its deployment is
a positive angle, and the radii as they are.
"""
from __future__ import annotations

import math

import numpy as np

from core.errors import InputError


class PulleyLoop:
    """Closed cable loop clamped to the pulleys of two revolute joints that share a carrier body."""

    def __init__(self, name: str, joint1, joint2, radius1: float, radius2: float, stiffness: float,
                 pretension: float = 0.0, damping: float = 0.0):
        from multibody.joints import RevoluteJoint

        for j in (joint1, joint2):
            if not isinstance(j, RevoluteJoint):
                raise InputError(f"cable loop '{name}': joint '{getattr(j, 'name', j)}' is a "
                                 f"{getattr(j, 'kind', type(j).__name__)} joint; the pulleys sit on revolute joints")
        if joint1 is joint2:
            raise InputError(f"cable loop '{name}': both pulleys are on joint '{joint1.name}'; give two hinges")
        for what, v, ok in (("radius1", radius1, radius1 > 0), ("radius2", radius2, radius2 > 0),
                            ("stiffness", stiffness, stiffness > 0), ("pretension", pretension, pretension >= 0),
                            ("damping", damping, damping >= 0)):
            if not (np.isfinite(v) and ok):
                raise InputError(f"cable loop '{name}': {what} = {v!r}: radii and stiffness must be > 0, "
                                 "pretension and damping >= 0")
        bodies1 = {joint1.marker1.body, joint1.marker2.body}
        bodies2 = {joint2.marker1.body, joint2.marker2.body}
        shared = [b for b in bodies1 & bodies2 if b is not None]
        if len(shared) != 1:
            raise InputError(f"cable loop '{name}': joints '{joint1.name}' and '{joint2.name}' share no body; a loop "
                             "runs along the body between two neighbouring hinges")
        carrier = shared[0]
        self.carrier = carrier
        # the pulleys: each joint's marker on the body away from the carrier
        self.pulley1 = joint1.marker1 if joint1.marker2.body is carrier else joint1.marker2
        self.pulley2 = joint2.marker1 if joint2.marker2.body is carrier else joint2.marker2
        self.name = name
        self.joint1, self.joint2 = joint1, joint2
        self.r1, self.r2 = float(radius1), float(radius2)
        self.k, self.T0, self.c = float(stiffness), float(pretension), float(damping)
        self.markers = tuple(dict.fromkeys((*joint1.markers, *joint2.markers)))
        self.phi0 = None
        self.d0 = None

    def initialise(self, state) -> None:
        """The assembled hinge angles and pulley distance are the loop's unstretched state (pretension only)."""
        self.phi0 = (state.joint_angle(self.joint1), state.joint_angle(self.joint2))
        self.d0 = self._pull(state)[3]

    # ------------------------------------------------------------------ kinematics
    def stretch(self, state) -> tuple[float, float]:
        """(e, ė): the stretch of the upper run (m) and its rate."""
        e = (self.r1 * (state.joint_angle(self.joint1) - self.phi0[0])
             - self.r2 * (state.joint_angle(self.joint2) - self.phi0[1]))
        ed = self.r1 * state.joint_angle_rate(self.joint1) - self.r2 * state.joint_angle_rate(self.joint2)
        return e, ed

    def tensions(self, t, state) -> tuple[float, float]:
        """(T₊, T₋), N: the two runs, pull-only."""
        key = (id(self), "tensions")
        hit = state.memo.get(key)
        if hit is not None:
            return hit
        e, ed = self.stretch(state)
        m1, m2, n, ell = self._pull(state)
        dd, ddot = ell - self.d0, float(n @ (m2.velocity - m1.velocity))
        out = (max(0.0, self.T0 + self.k * (dd + e) + self.c * (ddot + ed)),
               max(0.0, self.T0 + self.k * (dd - e) + self.c * (ddot - ed)))
        state.memo[key] = out          # evaluate, jacobian and marker_loads of one state share it
        return out

    def tension(self, t, state) -> float:
        """The larger run tension (N)."""
        return max(self.tensions(t, state))

    def slack(self, t, state) -> bool:
        """Whether a run is slack."""
        return min(self.tensions(t, state)) <= 0.0

    def _axis_row(self, state) -> np.ndarray:
        a = np.zeros(state.n_w)
        for joint, r in ((self.joint1, self.r1), (self.joint2, -self.r2)):
            for cols, row in state.joint_axis_jacobian(joint):
                a[cols] += r * row
        return a

    def _pull(self, state):
        """(marker states of the pulleys, unit vector 1 -> 2, distance), once per state."""
        key = (id(self), "pull")
        hit = state.memo.get(key)
        if hit is not None:
            return hit
        m1, m2 = state.marker(self.pulley1), state.marker(self.pulley2)
        d = m2.position - m1.position
        ell = math.sqrt(float(d @ d))
        out = state.memo[key] = (m1, m2, (d / ell if ell > 0 else np.zeros(3)), ell)
        return out

    # ------------------------------------------------------------------ force element
    def evaluate(self, t, state):
        """The generalized force (n_w,): the hinge torques of T₊ − T₋ and the pull T₊ + T₋ on the pulley markers."""
        tp, tm = self.tensions(t, state)
        f = -(tp - tm) * self._axis_row(state)
        _, _, n, _ = self._pull(state)
        pull = tp + tm
        if pull:
            state.generalized_force(self.pulley1, pull * n, out=f)
            state.generalized_force(self.pulley2, -pull * n, out=f)
        return f

    def jacobian(self, t, state):
        """(K, C), dense (n_w, n_w): k v vᵀ and c v vᵀ per taut run (v = b ± a), plus the pull's transverse term.

        b = ∂d/∂w (pulley distance), a the hinge rows r₁ ∂φ₁/∂w − r₂ ∂φ₂/∂w; the transverse term is
        (T₊ + T₋)/d Jᵀ (I − n nᵀ) J.
        """
        tp, tm = self.tensions(t, state)
        a = self._axis_row(state)
        m1, m2, n, ell = self._pull(state)
        J = np.zeros((3, state.n_w))            # δ(p₂ − p₁) = J δw
        if m2.Jp is not None:
            J[:, m2.columns] += m2.Jp
        if m1.Jp is not None:
            J[:, m1.columns] -= m1.Jp
        b = n @ J                               # δd = b δw
        K = np.zeros((state.n_w, state.n_w))
        C = np.zeros_like(K)
        for T, v in ((tp, b + a), (tm, b - a)):
            if T > 0.0:
                vv = np.outer(v, v)
                K += self.k * vv
                C += self.c * vv
        if ell > 0 and tp + tm > 0:
            K += (tp + tm) / ell * (J.T @ (np.eye(3) - np.outer(n, n)) @ J)
        return K, C

    def marker_loads(self, t, state):
        """[(marker, F, M)]: the hinge torques (N·m) on both markers of each joint and the pull (N) on the pulleys."""
        tp, tm = self.tensions(t, state)
        _, _, n, _ = self._pull(state)
        loads = []
        for joint, tau in ((self.joint1, -(tp - tm) * self.r1), (self.joint2, (tp - tm) * self.r2)):
            _, F1, _, _ = state.joint_frames(joint)
            z = F1[:, 2]
            loads += [(joint.marker1, np.zeros(3), -tau * z), (joint.marker2, np.zeros(3), tau * z)]
        loads += [(self.pulley1, (tp + tm) * n, np.zeros(3)), (self.pulley2, -(tp + tm) * n, np.zeros(3))]
        return loads

    def potential_energy(self, t, state) -> float:
        """Strain energy of the taut runs, Σ (T₀ + k s)²/2k with s = Δd ± e (dE/ds = T)."""
        e, _ = self.stretch(state)
        dd = self._pull(state)[3] - self.d0
        out = 0.0
        for s in (dd + e, dd - e):
            if self.T0 + self.k * s > 0:
                out += 0.5 * (self.T0 + self.k * s) ** 2 / self.k
        return out
