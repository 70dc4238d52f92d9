"""Static modal derivatives θ_ij = −K⁻¹ (∂K/∂q_j) φ_i (kind "modal_derivative").

The second-order shapes of model C: a displacement u = Σ φ_i q_i + ½ Σ θ_ij q_i q_j
follows the quadratic (shortening, membrane) response of the SVK solid that a
linear basis misses. With K_T(u) the SVK tangent stiffness and B the symmetric
quadratic force of reference.svk_expansion (f_int(u) = K u + B(u, u) + ...),

    (∂K_T/∂q_j) φ_i = ∂²f_int/∂u² [φ_i, φ_j] = 2 B(φ_i, φ_j),
    K θ_ij = −2 B(φ_i, φ_j)                     (symmetric: θ_ij = θ_ji),

the mass terms of the eigenproblem's derivative left out (the "static" modal
derivative). Only the m(m+1)/2 pairs i <= j are computed, all on one
factorisation and as one block (reduction.static_modes):

* **supported body** (Dirichlet rows in K and/or interface supports Cᵀu = 0,
  e.g. the clamped frame's interface): K θ = p with the supports held exactly;
* **free body**: K is singular, and p has a rigid-body part (the quadratic
  internal force balances moments about the *deformed* positions, not the
  reference ones), so θ is the inertia-relief solution K θ = (I − M R Rᵀ) p,
  Rᵀ M θ = 0 — the Buckens (mean-axis) frame, with the six-DOF 3-2-1 support
  of reduction.static_modes.inertia_relief_modes.

Units: θ_ij in m per unit q_i q_j (φ in m per unit q).
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from core.errors import InputError
from reduction.block_solve import DEFAULT_METHOD
from reduction.modeset import ModeSet
from reduction.static_modes import inertia_relief_modes, static_modes


def derivative_pairs(n: int, pairs=None) -> list[tuple[int, int]]:
    """The pairs (i, j), i <= j, of ``pairs`` (default: all of range(n)), checked against n modes."""
    if pairs is None:
        return [(i, j) for i in range(n) for j in range(i, n)]
    out = []
    for item in pairs:
        try:
            i, j = (int(k) for k in item)
        except (TypeError, ValueError):
            raise InputError(f"modal derivatives: pair {item!r} must be two mode indices (i, j)") from None
        if not (0 <= i < n and 0 <= j < n):
            raise InputError(f"modal derivatives: pair ({i}, {j}) out of range (the basis has {n} modes, 0..{n - 1})")
        out.append((min(i, j), max(i, j)))
    if len(set(out)) != len(out):
        raise InputError(f"modal derivatives: a pair is given twice in {list(pairs)} (θ_ij = θ_ji)")
    return out


def modal_derivatives(K: PETSc.Mat, M: PETSc.Mat, modes: ModeSet, quadratic_force, *, free: bool,
                      coords=None, rigid: ModeSet | None = None, constraints=(), pairs=None,
                      method: str = DEFAULT_METHOD, progress=None) -> ModeSet:
    """θ_ij for the pairs i <= j of ``modes`` (ModeSet, m shapes), on one factorisation.

    quadratic_force: callable(a, b) -> Vec, the symmetric quadratic SVK force B(a, b)
                     (reference.svk_expansion.QuadraticForce of the body).
    free:            the body is unsupported (K, M of the free body): inertia relief, Rᵀ M θ = 0;
                     needs ``coords`` (owned node coordinates) or ``rigid`` (M-orthonormal rigid modes).
    constraints:     interface-support Vecs (Cᵀθ = 0) of a supported body (free=False).
    pairs:           [(i, j)] (default all i <= j).
    Provenance "modal_derivatives": pairs, n_basis, factorisations, assemblies, support.
    """
    if not len(modes):
        raise InputError("modal derivatives: the basis mode set is empty")
    constraints = list(constraints)
    if free and constraints:
        raise InputError("modal derivatives: a free body takes no `constraints` (free=False for a supported body)")
    if "rigid" in modes.kinds:
        raise InputError("modal derivatives: the basis holds rigid modes, whose derivatives are not static shapes; "
                         "pass the elastic modes (modes.of_kind('eigen'))")
    todo = derivative_pairs(len(modes), pairs)
    if progress:
        progress(f"modal derivatives: {len(todo)} pairs of {len(modes)} modes "
                 f"({'inertia relief' if free else 'supported'}), one factorisation")
    loads = []
    for i, j in todo:
        p = quadratic_force(modes.vectors[i], modes.vectors[j])
        p.scale(-2.0)
        loads.append((f"{i},{j}", p))
    if free:
        sol = inertia_relief_modes(K, M, loads, coords=coords, rigid=rigid, method=method,
                                   prefix="nomo_md_", progress=progress)
        key = "inertia_relief"
    else:
        sol = static_modes(K, loads, constraints=constraints, method=method, prefix="nomo_md_", progress=progress)
        key = "static"
    for _, p in loads:
        p.destroy()
    gens = tuple(f"modal derivative ({modes.generators[i]}, {modes.generators[j]})" for i, j in todo)
    prov = {"modal_derivatives": {"pairs": [list(p) for p in todo], "n_basis": len(modes),
                                  "basis": list(modes.generators), "support": key,
                                  "factorisations": sol.provenance[key]["factorisations"],
                                  "block_method": method}}
    return ModeSet(sol.vectors, ("modal_derivative",) * len(todo), np.full(len(todo), np.nan), gens, "none", prov)
