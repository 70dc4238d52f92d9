"""Cable loops: one closed cable over frictionless pulleys, straight strands between markers, one tension.

    CableLoop(name, strands, stiffness, pretension=0.0, damping=0.0)

``strands`` = [(marker1, marker2), ...]: straight segments between markers
(inertial lines, the pulleys' markers included; a marker may end several
strands). Over frictionless pulleys the tension is the same in every strand:

    L = Σ_s ℓ_s,   L̇ = Σ_s n_s·(v₂ − v₁)_s,   T = max(0, T₀ + k (L − L₀) + c L̇)     (N)

with L₀ the total length at the assembled initial state (so T = T₀, the
pretension, there; set by :meth:`CableLoop.initialise`). Pull only: when the
expression is ≤ 0 the loop is slack (no force, zero Jacobian). Each strand
pulls its two markers toward each other with T. With J_s = Jp₂ − Jp₁
(δd_s = J_s δw) and a = Σ J_sᵀ n_s = ∂L/∂w the generalized force is f = −T a
and, when taut,

    K = k a aᵀ + Σ_s (T/ℓ_s) J_sᵀ (I − n_s n_sᵀ) J_s,     C = c a aᵀ

(the coupling of the strands through the common tension is k a aᵀ; left
out, as in SpringDamper: the derivatives of the marker Jacobians — the
moment arms turning with the bodies — and c ∂L̇/∂x). The potential energy
E = ½ k (L − L₀ + T₀/k)² = T²/2k when taut (dE/dL = T), 0 when slack.
"""
from __future__ import annotations

import numpy as np

from core.errors import InputError
from multibody.bodies import Marker


class CableLoop:
    """A closed cable loop of straight strands with one tension (see the module docstring)."""

    def __init__(self, name: str, strands, stiffness: float, pretension: float = 0.0, damping: float = 0.0):
        self.name = name
        where = f"cable loop '{name}'"
        try:
            strands = [tuple(s) for s in strands]
        except TypeError:
            raise InputError(f"{where}: strands = {strands!r}: give a list of (marker1, marker2) pairs") from None
        if not strands:
            raise InputError(f"{where}: no strands: give at least one (marker1, marker2) pair")
        for i, s in enumerate(strands):
            if len(s) != 2 or not all(isinstance(m, Marker) for m in s):
                raise InputError(f"{where}: strand {i} = {s!r}: give a pair of markers (body.marker(NAME) or "
                                 "ground.marker(NAME, point))")
            if _same(s[0], s[1]):
                raise InputError(f"{where}: strand {i} starts and ends at marker {s[0].label}: give two different "
                                 "markers (a strand is the straight segment between them)")
        for what, value, ok, fix in (("stiffness", stiffness, lambda v: v > 0, "give the loop's axial stiffness "
                                      "k = EA / L₀ > 0 (N/m)"),
                                     ("pretension", pretension, lambda v: v >= 0, "give T₀ >= 0 (N)"),
                                     ("damping", damping, lambda v: v >= 0, "give c >= 0 (N·s/m)")):
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise InputError(f"{where}: {what} = {value!r} is not a number; {fix}") from None
            if not (np.isfinite(v) and ok(v)):
                raise InputError(f"{where}: {what} = {value!r}; {fix}")
        self.strands = strands
        self.k, self.T0, self.c = float(stiffness), float(pretension), float(damping)
        self.stiffness, self.pretension, self.damping = self.k, self.T0, self.c
        uniq = []
        for s in strands:
            for m in s:
                if not any(_same(m, u) for u in uniq):
                    uniq.append(m)
        self.markers = tuple(uniq)
        self.free_length: float | None = None            # L₀ (m), set at assembly

    def __repr__(self) -> str:
        return f"CableLoop({self.name!r}, {len(self.strands)} strands, k={self.k:g}, T0={self.T0:g})"

    # ---------------------------------------------------------------- geometry
    def initialise(self, state) -> None:
        """L₀ = the total length at the assembled initial state (the tension there is the pretension)."""
        self.free_length = self.length(state)

    def _strands(self, state):
        """[(m1 state, m2 state, n, ℓ)] and (L, L̇)."""
        out = []
        L = Ld = 0.0
        for i, (a, b) in enumerate(self.strands):
            m1, m2 = state.marker(a), state.marker(b)
            d = m2.position - m1.position
            ell = float(np.linalg.norm(d))
            if not ell > 0:
                raise InputError(f"cable loop '{self.name}': strand {i} ({a.label} – {b.label}) has length 0 at "
                                 f"t = {state.t:.6g} s: its direction is undefined; keep the markers apart")
            n = d / ell
            out.append((m1, m2, n, ell))
            L += ell
            Ld += float(n @ (m2.velocity - m1.velocity))
        return out, L, Ld

    def length(self, state) -> float:
        """L = Σ strand lengths (m)."""
        return self._strands(state)[1]

    def _check(self) -> None:
        if self.free_length is None:
            raise InputError(f"cable loop '{self.name}': the free length is set when the system is assembled: add "
                             "it with system.add_force(loop) and assemble (or run) first")

    def _raw(self, L, Ld) -> float:
        self._check()
        return self.T0 + self.k * (L - self.free_length) + self.c * Ld

    def tension(self, t, state) -> float:
        """T (N) >= 0."""
        _, L, Ld = self._strands(state)
        return max(0.0, self._raw(L, Ld))

    def slack(self, t, state) -> bool:
        """True when the loop carries no tension (T₀ + k (L − L₀) + c L̇ <= 0)."""
        _, L, Ld = self._strands(state)
        return self._raw(L, Ld) <= 0.0

    # ---------------------------------------------------------------- force element
    def evaluate(self, t, state):
        """The generalized force (n_w,) of the tension T on every strand's markers; zero when slack."""
        geo, L, Ld = self._strands(state)
        T = self._raw(L, Ld)
        f = np.zeros(state.n_w)
        if T <= 0.0:
            return f
        for (a, b), (m1, m2, n, _) in zip(self.strands, geo):
            state.generalized_force(a, T * n, out=f)
            state.generalized_force(b, -T * n, out=f)
        return f

    def marker_loads(self, t, state):
        """[(marker, F, M)]: the inertial force (N) of the loop on each of its markers (M = 0)."""
        geo, L, Ld = self._strands(state)
        T = max(0.0, self._raw(L, Ld))
        loads = [np.zeros(3) for _ in self.markers]
        for (a, b), (_, _, n, _) in zip(self.strands, geo):
            loads[self._index(a)] += T * n
            loads[self._index(b)] -= T * n
        return [(mk, F, np.zeros(3)) for mk, F in zip(self.markers, loads)]

    def _index(self, mk) -> int:
        for i, u in enumerate(self.markers):
            if _same(mk, u):
                return i
        raise KeyError(mk.label)

    def jacobian(self, t, state):
        """(K, C) = (−∂f/∂x, −∂f/∂w) (n_w, n_w); zero when slack (see the module docstring for what is left out)."""
        geo, L, Ld = self._strands(state)
        T = self._raw(L, Ld)
        nw = state.n_w
        K = np.zeros((nw, nw))
        C = np.zeros((nw, nw))
        if T <= 0.0:
            return K, C
        a = np.zeros(nw)
        I3 = np.eye(3)
        for m1, m2, n, ell in geo:
            J = np.zeros((3, nw))
            if m2.Jp is not None:
                J[:, m2.columns] += m2.Jp
            if m1.Jp is not None:
                J[:, m1.columns] -= m1.Jp
            a += n @ J
            K += J.T @ ((T / ell) * (I3 - np.outer(n, n))) @ J
        aa = np.outer(a, a)
        K += self.k * aa
        if self.c:
            C += self.c * aa
        return K, C

    def potential_energy(self, t, state) -> float:
        """½ k (L − L₀ + T₀/k)² when taut, 0 when slack (J); −dE/dL = −T for c = 0."""
        _, L, _ = self._strands(state)
        self._check()
        e = L - self.free_length + self.T0 / self.k
        return 0.5 * self.k * e * e if e > 0 else 0.0


def _same(m1: Marker, m2: Marker) -> bool:
    """The same marker (the same body, or both on the ground, and the same name)."""
    if m1 is m2:
        return True
    if (m1.body is None) != (m2.body is None):
        return False
    if m1.body is not None and m1.body is not m2.body:
        return False
    if m1.body is None:
        return m1.name == m2.name and np.allclose(m1.point, m2.point)
    return m1.name == m2.name
