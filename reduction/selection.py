"""Model E: select eigenmodes by participation factors for given load states (paper section 3.5).

For each load state s (a nodal load vector: interface loads or any other), the
static deformation u_s of the supported body is computed (``static_deformations``:
one factorisation, the supports held exactly). Its modal coordinates in the
M-orthonormal set Φ are the M-orthogonal projection

    q_s = Φᵀ M u_s,

and mode k's share in the deformation at the points of interest — the
components c of interface motions Bᵀu (rows b_cᵀ, e.g. the six of point 20) — is

    d_{k,s,c} = (b_cᵀ φ_k) q_{k,s},        share_{k,s,c} = |d_{k,s,c}| / Σ_j |d_{j,s,c}|.

The participation factor of mode k is its largest share over load states and
components, factor_k = max_{s,c} share_{k,s,c}: 0.01 means that in no
component of interest, for no load state, does mode k carry more than 1 % of the
deformation (measured as the sum of the modes' absolute contributions, so
shares sum to 1 over the modes and each component counts in its own unit —
translations and rotations are never mixed). The points come in groups of
rows measured in one unit (an interface's translations, its rotations:
:func:`interface_points`); a component whose total Σ_j |d_{j,s,c}| is below
``negligible`` (1e-6) of the largest in its group for that load state is not
deformed by that state — its shares would be ratios of round-off — and is skipped.

The load states may also be given as interface loads (``interface_load_vector``: f = Σ L_c b_c, the
columns b_c of each interface's B being its unit loads), e.g. loads measured in a multibody run.
Their deformation is the body's in its own frame (``frame_deformations``): for a free body the
inertia-relief solution K u = (I − M R Rᵀ) f, Rᵀ M u = 0 (the loads less the rigid-body inertia
they drive); its modal coordinates are then q_k = φ_kᵀ f / ω_k² for the free-free eigenmodes
(φ_kᵀ M R = 0), which the tests use as the closed-form check.

``select_by_participation`` keeps the modes with factor ≥ threshold, or the
``count`` modes with the largest factors (the paper's "15 em-pf"), in their
original order. Rigid modes, if in the set, are always kept and get no factor.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from core.errors import InputError
from reduction.block_solve import DEFAULT_METHOD
from reduction.modeset import Dropped, ModeSet
from reduction.orthogonalise import gram, multi_dot
from reduction.static_modes import constrained_block_solve
from reference.algebra.constrained import ConstrainedSystem

# The set must be M-orthonormal for q = ΦᵀMu to be the modal coordinates.
ORTHONORMALITY_TOL = 1e-8
# A component's total below this fraction of the largest in its group: not deformed by that state.
NEGLIGIBLE = 1e-6


def static_deformations(K: PETSc.Mat, states, *, constraints=(), method: str = DEFAULT_METHOD,
                        prefix: str = "nomo_selection_") -> list:
    """[u_s]: K u_s = f_s with the supports (Dirichlet rows in K, interface rows ``constraints``)."""
    states = list(states)
    if not states:
        raise InputError("participation factors: no load states given (nodal load Vecs, e.g. model.load_vector())")
    system = ConstrainedSystem(K, list(constraints), prefix=prefix)
    try:
        U, _ = constrained_block_solve(system, states, method)
    finally:
        system.destroy()
    return U


def interface_load_vector(interfaces: dict, loads: dict) -> PETSc.Vec:
    """f = Σ_i Σ_c L_{i,c} b_{i,c}: the nodal load of the interface loads ``loads`` ({name: (Fx..Mz)}).

    interfaces: {name: Interface} of the body (b_{i,c}: column c of interface i's B, a unit load).
    """
    f = None
    for name, L in loads.items():
        iface = interfaces.get(name)
        if iface is None:
            raise InputError(f"interface loads name '{name}', which the body does not have "
                             f"(interfaces: {', '.join(interfaces)})")
        for c, v in zip(iface.columns, L):
            if f is None:
                f = c.duplicate()
                f.zeroEntries()
            if v != 0.0:
                f.axpy(float(v), c)
    if f is None:
        raise InputError("interface loads: none given (give {interface: [Fx, Fy, Fz, Mx, My, Mz]})")
    return f


def frame_deformations(K: PETSc.Mat, M: PETSc.Mat, loads, *, free: bool, rigid=None, coords=None,
                       constraints=(), method: str = DEFAULT_METHOD) -> list:
    """[u_s] of nodal loads in the body's own frame: inertia relief for a free body (``rigid``: its
    M-orthonormal rigid modes, or ``coords`` to build them), else K u = f held by ``constraints``
    (and the Dirichlet rows already in K)."""
    from reduction.static_modes import inertia_relief_modes

    loads = list(loads)
    if not free:
        return static_deformations(K, loads, constraints=constraints, method=method)
    if not loads:
        raise InputError("participation factors: no load states given (nodal load Vecs)")
    relieved = inertia_relief_modes(K, M, [(f"load state {k + 1}", f) for k, f in enumerate(loads)],
                                    coords=coords, rigid=rigid, method=method, prefix="nomo_selection_relief_")
    return list(relieved.vectors)


def interface_points(*interfaces) -> list[list]:
    """Point-of-interest groups of interfaces: [translations (m), rotations (rad)] of each."""
    return [g for iface in interfaces for g in (list(iface.columns[:3]), list(iface.columns[3:]))]


def participation_shares(modes: ModeSet, M: PETSc.Mat, deformations, points, *,
                         negligible: float = NEGLIGIBLE) -> np.ndarray:
    """(m, S, C) shares share_{k,s,c}; nan for rigid modes and for components the state does not deform.

    deformations: S static deformations (Vecs); points: groups of row Vecs b_c, one unit per group
    (:func:`interface_points`); C counts the rows of all groups in order.
    """
    deformations = list(deformations)
    groups = [list(g) for g in points]
    if not groups or not all(groups) or not all(isinstance(v, PETSc.Vec) for g in groups for v in g):
        raise InputError("participation factors: points must be groups of row Vecs, one unit per group "
                         "(reduction.selection.interface_points(interfaces['p20']))")
    G = gram(modes.vectors, M)
    err = float(np.abs(G - np.eye(len(modes))).max())
    if not err < ORTHONORMALITY_TOL:
        raise InputError(f"participation factors need an M-orthonormal set: max |ΦᵀMΦ − I| = {err:.1e} "
                         f"(tol {ORTHONORMALITY_TOL:.0e}); orthogonalise it first")
    elastic = np.array([k != "rigid" for k in modes.kinds])
    Mu = []
    for u in deformations:
        y = M.createVecLeft()
        M.mult(u, y)
        Mu.append(y)
    q = np.array([multi_dot(modes.vectors, y) for y in Mu]).T           # (m, S)
    rows = [v for g in groups for v in g]
    b = np.array([multi_dot(modes.vectors, p) for p in rows]).T          # (m, C): b_cᵀ φ_k
    d = np.abs(b[:, None, :] * q[:, :, None])                            # (m, S, C)
    d[~elastic] = 0.0
    total = d.sum(axis=0)                                                # (S, C)
    deformed = np.zeros_like(total, dtype=bool)
    start = 0
    for g in groups:
        sl = slice(start, start + len(g))
        biggest = total[:, sl].max(axis=1, keepdims=True)
        deformed[:, sl] = (total[:, sl] > negligible * biggest) & (biggest > 0)
        start += len(g)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(deformed[None], d / total[None], np.nan)
    share[~elastic] = np.nan
    return share


def participation_factors(modes: ModeSet, M: PETSc.Mat, deformations, points, *,
                          negligible: float = NEGLIGIBLE) -> np.ndarray:
    """(m,) factor_k = max over load states and deformed components of mode k's share (nan for rigid modes)."""
    share = participation_shares(modes, M, deformations, points, negligible=negligible)
    m = share.shape[0]
    flat = share.reshape(m, -1)
    out = np.full(m, np.nan)
    for k in range(m):
        row = flat[k][np.isfinite(flat[k])]
        if row.size:
            out[k] = row.max()
    return out


def select_by_participation(modes: ModeSet, factors, *, threshold: float | None = 0.01,
                            count: int | None = None) -> tuple[ModeSet, list[Dropped]]:
    """Keep modes with factor ≥ threshold (or the ``count`` largest); rigid modes always stay."""
    factors = np.asarray(factors, dtype=float)
    if factors.shape != (len(modes),):
        raise InputError(f"select: {factors.size} factors for {len(modes)} modes")
    elastic = [i for i, k in enumerate(modes.kinds) if k != "rigid"]
    if count is not None:
        if int(count) != count or not 1 <= count <= len(elastic):
            raise InputError(f"select: count = {count!r} must be a whole number in 1..{len(elastic)} "
                             "(the elastic modes of the set)")
        order = sorted(elastic, key=lambda i: -factors[i])
        chosen = set(order[:int(count)])
        rule = f"not among the {int(count)} largest factors (smallest kept {factors[order[int(count) - 1]]:.3g})"
    else:
        if threshold is None or not 0 < threshold < 1:
            raise InputError(f"select: threshold = {threshold!r} must lie in (0, 1) (e.g. 0.01 for a 1 % share)")
        chosen = {i for i in elastic if factors[i] >= threshold}
        rule = f"below the threshold {threshold:.3g}"
    keep, dropped = [], []
    for i in range(len(modes)):
        if modes.kinds[i] == "rigid" or i in chosen:
            keep.append(i)
        else:
            dropped.append(Dropped(modes.generators[i], modes.kinds[i],
                                   f"participation factor {factors[i]:.3g} {rule}", float(factors[i])))
    return modes.subset(keep), dropped
