"""Round-off bounds of the mesh integrals group_measure / group_centroid on cells exact for their element.

meshes.checks._integrate sums t_i = w_q det J(ξ_q) over the Gauss points of every cell (rule Gauss(3p) for
order p; det J comes from gmsh) and the first moment Σ t_i x_i. On straight-sided cells of a flat-faced
geometry det J is constant per cell, the rule integrates it exactly, and the sum is the geometry's volume
(area) in exact arithmetic. What remains is floating point, bounded here from the mesh itself (Higham,
*Accuracy and Stability of Numerical Algorithms*, §3.1), so that the bound holds for every summation
order, FMA use and BLAS kernel (the first moment is a BLAS matrix-vector product):

1. gmsh's tabulated rule: its weights sum to the reference measure only to the table's precision,
   ρ_w = |Σ w_q / |ref| − 1|, and its first moment to μ = max_c |Σ w_q ξ_q,c − m_c| / |ref|. Both are read from
   gmsh at run time (Gauss3 on tetrahedra: ρ_w 2e-15; Gauss6: 4.2e-13), never copied from a run.
2. each term: a column J_c = Σ_a x_a ∂N_a/∂ξ_c of the Jacobian carries the node coordinates' own error (a
   gmsh node on a plane, a circle or a swept copy of one is a chain of at most 16 flops on coordinates
   no larger than X, hence within γ_16·X of the exact point) and the k-term sum's rounding, so
   |δJ_c| ≤ (γ_16 + γ_k)·X·Σ_a |∂N_a/∂ξ_c|. The determinant (a d-volume) then moves by at most
   Σ_c |δJ_c| Π_{c'≠c} |J_c'| (Hadamard), relative H·Σ_c |δJ_c| / |J_c| with H = Π_c |J_c| / det J ≥ 1 the
   inverse scaled Jacobian: the cancellation X/h of coordinates of size X in cells of size h, times the
   cell's distortion. gmsh's own evaluation of det adds γ_6·H. (Interior nodes' errors cancel between
   neighbouring cells; counting them per cell keeps the bound safe.)
3. the sum of the n terms: γ_n Σ|t_i| (tests/tolerances.sum_bound), whatever the order.

The centroid F/V adds the quadrature points' coordinate error, the rule's first-moment error
Σ|t_i| Σ_c |J_c| μ and the gemv's γ_n Σ|t_i||x_i|; |δc| ≤ (|δF| + |c||δV|)/V + ε|c|.

The bounds are rigorous worst cases; they sit near 1e-13 to 1e-11 relative on the meshes of these tests,
while the geometric errors the tests are there to catch (a missing bracket, a cell layer too many, a
face tagged on the wrong side) are 1e-4 and larger.
"""
from __future__ import annotations

from dataclasses import dataclass

import gmsh
import numpy as np

from tests.tolerances import EPS, gamma

#: Round-off of the scaled Jacobian q = det J / Π|J_c| as meshes.checks computes it: gmsh's determinant
#: (γ_6 relative to Π|J_c|, i.e. γ_6·H with H = Π|J_c| / det J = 1/q, or √2/q for tetrahedra), three
#: 3-term norms, their product and the division: at most γ_32·H in all. Errors of the columns J_c
#: themselves (node coordinates of size X in cells of size h: relative (γ_k + ε)X/h per column) move det J
#: by H·Σ_c |δJ_c|/|J_c| (Hadamard) but Π|J_c| alike along the columns; for box cells (J diagonal) the
#: two cancel to first order and leave (X/h·γ)^2 ~ 1e-25.
QUALITY_EVAL = gamma(32)

#: A node computed by gmsh/OCC on the exact geometry: a chain of at most 16 flops on coordinates <= X.
NODE = gamma(16)

# Reference elements of gmsh: measure and centroid (local coordinates).
_REFERENCE = {
    "Tetrahedron": (1.0 / 6.0, np.full(3, 0.25)),
    "Triangle": (0.5, np.array([1.0 / 3.0, 1.0 / 3.0, 0.0])),
    "Hexahedron": (8.0, np.zeros(3)),
    "Quadrilateral": (4.0, np.zeros(3)),
}


@dataclass(frozen=True)
class MeasureBound:
    """Absolute round-off bounds of group_measure (m^3 or m^2) and of each coordinate of group_centroid (m)."""

    measure: float
    centroid: float
    n_terms: int          # Gauss-point terms summed
    rule: float           # largest ρ_w of the rules used
    conditioning: float   # largest per-term relative error from item 2 (H·(X/h) in effect)

    def rel(self, value: float) -> float:
        """The measure bound relative to ``value`` (for pytest.approx(rel=...))."""
        return self.measure / abs(value)


def _rule(etype: int, order: int, dim: int):
    name = gmsh.model.mesh.getElementProperties(etype)[0].split()[0]
    ref, centre = _REFERENCE[name]
    local, weights = gmsh.model.mesh.getIntegrationPoints(etype, f"Gauss{3 * order}")
    xi = np.asarray(local).reshape(-1, 3)
    w = np.asarray(weights)
    rho_w = abs(w.sum() / ref - 1.0)
    mu = float(np.abs(w @ xi - ref * centre)[:dim].max() / ref)
    return local, w, rho_w, mu


def measure_bound(dim: int, name: str) -> MeasureBound:
    """Round-off bounds of group_measure(dim, name) and group_centroid(dim, name) (see the module text).

    Valid where the mesh is exact for its elements (straight-sided cells, flat faces); on curved cells
    the quadrature's own error comes on top and is the business of the test's theory.
    """
    tag = {gmsh.model.getPhysicalName(d, t): t for d, t in gmsh.model.getPhysicalGroups(dim)}[name]
    _, coords, _ = gmsh.model.mesh.getNodes()
    X = float(np.linalg.norm(np.asarray(coords).reshape(-1, 3), axis=1).max())   # largest node distance from 0
    abs_t, abs_tx, err_t, err_x, moment = [], [], [], [], []
    n_blocks = 0
    rule_max = cond_max = 0.0
    for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
        for etype in gmsh.model.mesh.getElementTypes(dim, int(entity)):
            _, _, order, k, _, _ = gmsh.model.mesh.getElementProperties(etype)
            local, w, rho_w, mu = _rule(etype, order, dim)
            nq = len(w)
            jac, det, coord = gmsh.model.mesh.getJacobians(etype, local, int(entity))
            cols = np.asarray(jac).reshape(-1, nq, 3, 3)[:, :, :dim, :]     # J_c as rows
            det = np.asarray(det).reshape(-1, nq)
            x = np.linalg.norm(np.asarray(coord).reshape(-1, nq, 3), axis=2)
            _, grads, _ = gmsh.model.mesh.getBasisFunctions(etype, local, "GradLagrange")
            g = np.abs(np.asarray(grads).reshape(nq, k, 3)).sum(axis=1)[:, :dim]   # Σ_a |∂N_a/∂ξ_c| (nq, dim)
            _, vals, _ = gmsh.model.mesh.getBasisFunctions(etype, local, "Lagrange")
            s = np.abs(np.asarray(vals).reshape(nq, k)).sum(axis=1)              # Σ_a |N_a| (nq,)
            norms = np.linalg.norm(cols, axis=3)                                 # |J_c| (cells, nq, dim)
            H = np.prod(norms, axis=2) / np.abs(det)
            rel = H * ((NODE + gamma(k)) * X * (g[None] / norms).sum(axis=2) + gamma(6)) + rho_w + EPS
            t = np.abs(det) * w[None, :]
            abs_t.append(t.ravel())
            abs_tx.append((t * x).ravel())
            err_t.append((t * rel).ravel())
            err_x.append((t * (x * rel + (NODE + gamma(k)) * X * s[None, :] + rho_w * X)).ravel())
            moment.append((t * norms.sum(axis=2) * mu).ravel())
            n_blocks += 1
            rule_max = max(rule_max, rho_w)
            cond_max = max(cond_max, float(rel.max()))
    abs_t, abs_tx = np.concatenate(abs_t), np.concatenate(abs_tx)
    n = abs_t.size + n_blocks
    V = abs_t.sum()
    b_measure = float(np.concatenate(err_t).sum() + gamma(n) * V)
    b_first = float(np.concatenate(err_x).sum() + np.concatenate(moment).sum() + gamma(n) * abs_tx.sum())
    c = abs_tx.sum() / V  # |centroid| <= Σ|t||x| / Σ|t|
    b_centroid = (b_first + c * b_measure) / V + EPS * c
    return MeasureBound(b_measure, float(b_centroid), int(abs_t.size), rule_max, cond_max)
