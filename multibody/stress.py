"""Stress recovery from modal coordinates: σ(t) = Σ_j q_j(t) σ(φ_j) per cell, and its von Mises stress.

The modal data file's stress modes (/stress_modes/values, `options.stress_modes = true`) are the cell
means of each mode's linear-elastic stress, σ̄_c(φ_j) = (1/|c|) ∫_c σ(φ_j) dV: the L2 projection of
σ(φ_j) onto piecewise constants (reference/stress_modes.py). The stress of a deformed body is then the
same linear combination as its displacement, exact for the modes kept (the floating frame carries the
rigid motion, which causes no stress). Cell means smooth a stress gradient over one cell: the peak of
a cell mean lies below the pointwise peak by the stress's variation across the cell (finer meshes
near a peak bring it closer).

von Mises: σ_v = √(½((σxx−σyy)² + (σyy−σzz)² + (σzz−σxx)²) + 3(σyz² + σxz² + σxy²)), Voigt order
xx, yy, zz, yz, xz, xy. A named point (a marker) reads the cell whose centre is nearest to it.
"""
from __future__ import annotations

import numpy as np

from core.errors import InputError


def von_mises(s: np.ndarray) -> np.ndarray:
    """(..., 6) Voigt stresses (Pa) -> (...,) von Mises stresses (Pa)."""
    xx, yy, zz, yz, xz, xy = (s[..., k] for k in range(6))
    return np.sqrt(0.5 * ((xx - yy) ** 2 + (yy - zz) ** 2 + (zz - xx) ** 2) + 3.0 * (yz ** 2 + xz ** 2 + xy ** 2))


class StressRecovery:
    """The cell stresses of one body from its modal coordinates q (m,): ``cells(q)`` (c, 6), ``von_mises(q)`` (c,).

    values (m, c, 6) Pa per unit q; centres (c, 3) m, body frame.
    """

    def __init__(self, values: np.ndarray, centres: np.ndarray, name: str = "body"):
        self.values = np.asarray(values, dtype=float)
        self.centres = np.asarray(centres, dtype=float)
        self.name = name
        m, c, six = self.values.shape
        self._flat = self.values.reshape(m, c * six)

    @classmethod
    def from_modal_data(cls, data, name: str, n_modes: int) -> "StressRecovery":
        """From a ModalData's /stress_modes (all ``n_modes`` of the file's modes, as a scene builds the body)."""
        src = data.source or "modal data"
        if "/stress_modes/values" not in data:
            raise InputError(f"{src}: body '{name}' has no stress modes (/stress_modes/values), which the output "
                             "quantity 'stresses' reads: set options.stress_modes = true for it (in the scene: "
                             "set = {\"options.stress_modes\" = true}, or --body-set options.stress_modes=true)")
        if n_modes != data.n_modes:
            raise InputError(f"body '{name}' has {n_modes} modal coordinates, its file {src} {data.n_modes} modes: "
                             "stress recovery reads bodies built with all of their file's modes")
        return cls(data["/stress_modes/values"], data["/stress_modes/cell_centres"], name)

    @property
    def n_cells(self) -> int:
        """Number c of cells."""
        return int(self.centres.shape[0])

    def cells(self, q) -> np.ndarray:
        """(c, 6) cell-mean stresses (Pa, body axes) at modal coordinates q (m,)."""
        return (np.asarray(q, dtype=float) @ self._flat).reshape(self.n_cells, 6)

    def von_mises(self, q) -> np.ndarray:
        """(c,) von Mises stress of every cell (Pa) at q."""
        return von_mises(self.cells(q))

    def nearest_cell(self, point) -> int:
        """The cell whose centre is nearest to ``point`` (m, body frame)."""
        d = np.linalg.norm(self.centres - np.asarray(point, dtype=float).reshape(1, 3), axis=1)
        return int(np.argmin(d))

    def peak(self, t: np.ndarray, q: np.ndarray) -> dict:
        """The largest von Mises stress over the cells and the times t (T,) of q (T, m): value (Pa), t (s),
        cell and its centre (m, body frame)."""
        best = (-1.0, 0, 0)
        for k in range(len(t)):
            vm = self.von_mises(q[k])
            c = int(np.argmax(vm))
            if vm[c] > best[0]:
                best = (float(vm[c]), k, c)
        value, k, c = best
        return {"value_pa": value, "t": float(t[k]), "cell": c, "at_m": self.centres[c].tolist()}
