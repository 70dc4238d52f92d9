"""Geometric stiffening of one flexible body: K_geo(t) = Σ_j L_j(t) K̂_geo,j (paper eq. 21).

The modal data file holds, per unit load case j, the projected matrix
/geometric_stiffness/<case> = Φᵀ K̂_geo,j Φ (m × m) with the case's
attributes (reference/unit_geometric_stiffness.py writes them):

* interface cases ``<interface>.Fx`` … ``<interface>.Mz``: L_j is the
  component of the load the body receives at that interface's reference
  point, force (N) and moment (N·m) in body-frame components — the sum of
  the joint reactions and applied marker loads there;
* inertia cases (the d'Alembert body force −ρ a(x), a(x) = a₀ + A x, body
  frame): ``a_x, a_y, a_z`` with L = a₀ = Aᵀ(v̇ − g) (the frame acceleration
  less gravity), ``alpha_x …`` with L = ω̇, and ``omega_ij`` (i ≤ j) with
  L = ω_i ω_j, so that Σ_{i≤j} ω_iω_j A_ij = ω ω ᵀ − ω·ω I.

The loads of the current Newton iterate are used (no lag), so the term is
as implicit as the rest of the residual; the iteration matrix gets
K_geo(L) at each refresh. The file's mode order is kept; a body with a mode
subset takes the matching rows and columns.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import InputError

_COMPONENTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
_AXES = "xyz"


@dataclass(frozen=True)
class LoadCase:
    """A unit load case of /geometric_stiffness: its name, kind, interface and component index."""

    name: str
    kind: str                 # "interface" | "acceleration" | "angular_acceleration" | "omega"
    interface: str = ""
    index: tuple = ()         # component index (interface: 0..5; acceleration: (i,); omega: (i, j))


def parse_case(name: str, attrs: dict | None, source: str) -> LoadCase:
    """The load a case name stands for ("tip.Fz", "a_x", "alpha_y", "omega_xz")."""
    attrs = attrs or {}
    if attrs.get("kind") == "interface" or "." in name:
        iface, _, comp = name.rpartition(".")
        if comp not in _COMPONENTS:
            raise InputError(f"{source}: /geometric_stiffness/{name}: component '{comp}' is not one of "
                             f"{', '.join(_COMPONENTS)}")
        return LoadCase(name, "interface", str(attrs.get("interface") or iface), (_COMPONENTS.index(comp),))
    if name.startswith("alpha_") and len(name) == 7 and name[6] in _AXES:
        return LoadCase(name, "angular_acceleration", index=(_AXES.index(name[6]),))
    if name.startswith("a_") and len(name) == 3 and name[2] in _AXES:
        return LoadCase(name, "acceleration", index=(_AXES.index(name[2]),))
    if name.startswith("omega_") and len(name) == 8 and name[6] in _AXES and name[7] in _AXES:
        return LoadCase(name, "omega", index=(_AXES.index(name[6]), _AXES.index(name[7])))
    raise InputError(f"{source}: /geometric_stiffness/{name}: unknown load case (known: <interface>.Fx … Mz, "
                     "a_x … a_z, alpha_x … alpha_z, omega_xx … omega_zz)")


class GeometricStiffening:
    """The unit matrices of one body and the map from its current loads to K_geo (m × m)."""

    def __init__(self, cases: list[LoadCase], matrices: np.ndarray, source: str = "body"):
        self.cases = list(cases)
        self.matrices = np.asarray(matrices, dtype=float)          # (n_cases, m, m)
        self.source = source
        self.interfaces = sorted({c.interface for c in self.cases if c.kind == "interface"})
        self._iface_rows = {n: [(k, c.index[0]) for k, c in enumerate(self.cases)
                                if c.kind == "interface" and c.interface == n] for n in self.interfaces}
        self._acc = [(k, c.index[0]) for k, c in enumerate(self.cases) if c.kind == "acceleration"]
        self._alpha = [(k, c.index[0]) for k, c in enumerate(self.cases) if c.kind == "angular_acceleration"]
        self._omega = [(k, c.index) for k, c in enumerate(self.cases) if c.kind == "omega"]
        self.calls = 0

    @classmethod
    def from_modal_data(cls, data, sel: np.ndarray):
        """The unit matrices of a modal data file for the modes ``sel`` (indices into the file's modes)."""
        src = data.source or "modal data"
        names = data.geometric_stiffness_cases
        if not names:
            raise InputError(f"{src}: geometric stiffening needs /geometric_stiffness/<case> matrices, which this "
                             "file lacks; reduce the body with options.geometric_stiffness = true "
                             "(`nomo reduce`), or switch the effect off")
        cases = [parse_case(n, data.attrs.get(f"/geometric_stiffness/{n}"), src) for n in names]
        mats = np.stack([np.asarray(data[f"/geometric_stiffness/{n}"], dtype=float)[np.ix_(sel, sel)] for n in names])
        return cls(cases, mats, src)

    @property
    def n_modes(self) -> int:
        """Number m of modes of the matrices."""
        return int(self.matrices.shape[1])

    def loads(self, interface_loads: dict, a0: np.ndarray, alpha: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """L (n_cases,): interface_loads {name: (6,) body-frame F, M}; a0, alpha, omega (3,) body frame."""
        L = np.zeros(len(self.cases))
        for name, rows in self._iface_rows.items():
            load = interface_loads.get(name)
            if load is not None:
                for k, c in rows:
                    L[k] = load[c]
        for k, i in self._acc:
            L[k] = a0[i]
        for k, i in self._alpha:
            L[k] = alpha[i]
        for k, (i, j) in self._omega:
            L[k] = omega[i] * omega[j]
        return L

    def matrix(self, L: np.ndarray) -> np.ndarray:
        """K_geo = Σ_j L_j K̂_j (m, m)."""
        self.calls += 1
        return (L @ self._flat).reshape(self.n_modes, self.n_modes)

    @property
    def _flat(self) -> np.ndarray:
        flat = self.__dict__.get("_flat_matrices")
        if flat is None:
            flat = self._flat_matrices = np.ascontiguousarray(self.matrices.reshape(len(self.cases), -1))
        return flat

    def gather_plan(self, plan, body: str):
        """Index arrays that gather L from a system's interface-load array (System._interface_plan ``plan``:
        slot of (body, interface) -> row; a row of 6 body-frame F, M), cached per plan."""
        held = self.__dict__.get("_gather")
        if held is not None and held[0] is plan:
            return held[1]
        slot = {k: s for s, k in enumerate(plan.keys)}
        ik, iflat = [], []
        for name, rows in self._iface_rows.items():
            s = slot[(body, name)]
            for k, c in rows:
                ik.append(k)
                iflat.append(6 * s + c)
        g = tuple(np.array(v, dtype=int) for v in (
            ik, iflat, [k for k, _ in self._acc], [i for _, i in self._acc], [k for k, _ in self._alpha],
            [i for _, i in self._alpha], [k for k, _ in self._omega], [i for _, (i, _) in self._omega],
            [j for _, (_, j) in self._omega]))
        self._gather = (plan, g)
        return g

    def matrix_from(self, loads_flat, a0, alpha, omega, gather) -> np.ndarray:
        """K_geo (m, m) from the flat interface-load array of a system and the body's a₀, α, ω (body frame),
        gathered with ``gather`` (gather_plan): the same L as loads(), by index."""
        ik, iflat, ak, ai, lk, li, ok, oi, oj = gather
        L = np.empty(len(self.cases))
        L[ik] = loads_flat[iflat]
        L[ak] = a0[ai]
        L[lk] = alpha[li]
        L[ok] = omega[oi] * omega[oj]
        return self.matrix(L)

    def buckling_factor(self, K: np.ndarray, L: np.ndarray) -> float:
        """Smallest μ > 0 with det(K + μ K_geo(L)) = 0 (inf if none): the load multiple that buckles the reduced model.

        A diagnostic of the validity monitor (it does not count as an evaluation of the effect).
        """
        Kg = np.tensordot(L, self.matrices, axes=1)
        if not np.any(Kg):
            return float("inf")
        import scipy.linalg

        try:
            mu = scipy.linalg.eigvals(-Kg, K)     # K_geo x = −(1/μ) K x  ⇔  (K + μ K_geo) x = 0
        except (np.linalg.LinAlgError, ValueError):
            return float("inf")
        mu = mu[np.isfinite(mu) & (np.abs(mu.imag) <= 1e-9 * np.abs(mu).max(initial=1.0))].real
        mu = mu[mu > 0]
        return float(1.0 / mu.max()) if mu.size else float("inf")
