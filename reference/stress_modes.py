"""Stress modes: the stress field σ(φ) of a displacement shape, per cell, for stress recovery.

A reduced model recovers stresses as σ(x, t) = Σ_j q_j σ(φ_j)(x), so the modal
data file stores σ(φ_j) once per mode. nomo stores the cell mean
σ̄_c = (1/|c|) ∫_c σ(φ) dV (the L2 projection onto piecewise constants; the rule
of reference.quadrature's "stress" kind is exact for it on affine cells, and the
cell volumes |c| are integrals of the same rule), at the cell centre given by the DG0
DOF coordinates (the mean of the cell's vertices).
"""
from __future__ import annotations

import numpy as np
import ufl

from reference import dolfinx_compat as dfx
from reference import quadrature
from reference.elasticity import ElasticBody, sigma

# Voigt order of the six stored components (Exudyn's postProcessingModes use the same).
VOIGT = ("xx", "yy", "zz", "yz", "xz", "xy")
_VOIGT_INDEX = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


class CellStress:
    """Assembles cell-mean stresses of displacement Vecs; the forms are compiled once."""

    def __init__(self, eb: ElasticBody, degree: int | None = None):
        mesh = eb.mesh
        self.eb = eb
        self.T = dfx.tensor_space(mesh, "DG", 0)
        Q = dfx.scalar_space(mesh, "DG", 0)
        self.u = eb.function("shape")
        dx = quadrature.dx(eb, "stress", degree)
        self.form = dfx.form(ufl.inner(sigma(self.u, eb.lam, eb.mu), ufl.TestFunction(self.T)) * dx)
        vol = dfx.assemble_vector(dfx.form(ufl.TestFunction(Q) * dx))
        im = Q.dofmap.index_map
        self.n_owned = im.size_local
        self.first_cell = int(im.local_range[0])
        self.volumes = vol.getArray(readonly=True)[: self.n_owned].copy()
        vol.destroy()
        self.centres = Q.tabulate_dof_coordinates()[: self.n_owned].copy()

    def __call__(self, vec) -> np.ndarray:
        """(n_owned_cells, 6) cell means of σ(u) in Pa per unit of u, Voigt order :data:`VOIGT`."""
        n = self.u.x.array.size
        owned = vec.getArray(readonly=True)
        self.u.x.array[: owned.size] = owned
        self.u.x.array[owned.size: n] = 0.0
        self.u.x.scatter_forward()
        b = dfx.assemble_vector(self.form)
        arr = b.getArray(readonly=True)[: 9 * self.n_owned].reshape(self.n_owned, 3, 3)
        b.destroy()
        out = np.column_stack([arr[:, i, j] for i, j in _VOIGT_INDEX]) / self.volumes[:, None]
        return out
