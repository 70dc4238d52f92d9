"""Displacement gradients of shape vectors at the quadrature points, for tensors built point by point.

For each owned cell and each point of the quadrature rule the nonlinear
analyses use (reference.hyperelastic: degree 2p, basix's default rule), this
gives the displacement gradients G_i = ∇φ_i (3 × 3, G[k, l] = ∂φ_k/∂X_l,
dimensionless per unit of the shape's amplitude) of m shape vectors, the
weight w = ŵ |det J| (m³: the reference weight times the Jacobian; Σ w = the
owned volume) and the Lamé parameters λ, μ (Pa) there. A sum
Σ_points w · g(G_1, ..., G_m, λ, μ) over all ranks is then the same
quadrature of the same integrand as the assembled SVK forms — exact
identities between the two hold to round-off.

Points come in chunks of whole cells so that the memory stays bounded; the
collective work (ghost updates of the m shapes) is done once, when the
iterator is made, so ranks may take different numbers of chunks.
"""
from __future__ import annotations

import dolfinx
import numpy as np
import ufl

from reference import dolfinx_compat as dfx
from reference.elasticity import ElasticBody
from reference.hyperelastic import default_quadrature_degree


class QuadratureGradients:
    """∇φ of PETSc Vecs (the layout of ``eb.V``) at the quadrature points of this rank's cells."""

    def __init__(self, eb: ElasticBody, quadrature_degree: int | None = None):
        self.eb = eb
        mesh = eb.mesh
        self.degree = default_quadrature_degree(eb) if quadrature_degree is None else int(quadrature_degree)
        points, self.reference_weights = dfx.quadrature_rule(mesh, self.degree)
        self.n_points_per_cell = len(self.reference_weights)
        self.u = dolfinx.fem.Function(eb.V, name="shape")
        self._grad = dfx.expression(ufl.grad(self.u), points)
        self._geo = dfx.expression(ufl.as_vector([abs(ufl.JacobianDeterminant(mesh)), eb.lam, eb.mu]), points)
        self.n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
        self._n_owned = eb.V.dofmap.index_map.size_local * eb.V.dofmap.index_map_bs

    @property
    def n_points(self) -> int:
        """Quadrature points on this rank's owned cells."""
        return self.n_cells * self.n_points_per_cell

    def ghosted(self, vec) -> np.ndarray:
        """Owned and ghost values of a Vec (collective: a ghost update)."""
        self.u.x.array[: self._n_owned] = vec.getArray(readonly=True)
        self.u.x.scatter_forward()
        return self.u.x.array.copy()

    def chunks(self, vectors, max_points: int = 20000):
        """Iterate over (G (m, p, 3, 3), w (p,), λ (p,), μ (p,)) for chunks of p <= max_points points.

        Collective when called (ghost values of every vector); the iteration itself is local.
        """
        arrays = [self.ghosted(v) for v in vectors]
        mesh = self.eb.mesh
        q = self.n_points_per_cell
        per_chunk = max(1, int(max_points) // q)

        def generate():
            for start in range(0, self.n_cells, per_chunk):
                cells = np.arange(start, min(start + per_chunk, self.n_cells), dtype=np.int32)
                geo = dfx.eval_expression(self._geo, mesh, cells).reshape(len(cells) * q, 3)
                w = (geo[:, 0].reshape(len(cells), q) * self.reference_weights).reshape(-1)
                G = np.empty((len(arrays), len(cells) * q, 3, 3))
                for i, a in enumerate(arrays):
                    self.u.x.array[:] = a
                    G[i] = dfx.eval_expression(self._grad, mesh, cells).reshape(len(cells) * q, 3, 3)
                yield G, w, geo[:, 1].copy(), geo[:, 2].copy()

        return generate()
