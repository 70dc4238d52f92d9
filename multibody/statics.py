"""The linear static response of one reduced body held at its interfaces: a modal static solve.

A body reduced to a modal data file (reduction/modal_data.py) is loaded by forces and moments at
interfaces and held by supports on interface motions (a case file's ``kind = "interface"``
supports and its loads, reference/case.py). The unknowns are the small rigid motion r of the
body's frame (translation t and rotation θ of the coordinate origin, 6) and the modal coordinates
q (m). The motion of interface i at its reference point p_i is

    u_i = T_i r + Ψ_i q,     T_i = [[I, −[p_i]×], [0, I]],     Ψ_i = B_iᵀΦ  (/interfaces/<i>/motion)

(the rigid part of the fit is exact: B_iᵀ of a rigid field is the rigid motion at p_i). With the
modal stiffness K̃ = ΦᵀKΦ (/reduced/stiffness; rigid motions store no energy), the loads' work
Σ_j F_jᵀ u_j and the supports G x = 0 (the held components of the u_i), the solution is the
stationary point of ½ qᵀK̃q − Σ_j F_jᵀu_j on {G x = 0}:

    [ K_x  Gᵀ ] [x]   [f]      K_x = diag(0₆, K̃),  f = Σ_j [T_j, Ψ_j]ᵀ F_j,  x = (r, q),
    [ G    0  ] [λ] = [0],     λ: the support reactions (N, N·m).

This is the Galerkin (Ritz) solution of the nodal problem in the space spanned by the six rigid
motions and the modes — the same numbers as projecting the nodal K, the loads B_jF_j and the
constraints Bᵀu onto that space, computed from the modal data file alone. Its error against the
nodal static solution is the mode set's truncation error, the quantity a mode-quality study
measures (the paper's Tables 2 and 3). A Dirichlet support (every node of a patch held) has no
modal counterpart and is refused, as are supports that leave the body a mechanism.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import InputError, NumericalError
from reference.components import COMPONENTS, skew

__all__ = ["StaticResponse", "modal_static"]

# cond of the KKT matrix above this: the supports do not hold the rigid motion (a mechanism), or the
# modal stiffness is singular; an SPD K̃ with six independent support rows stays far below it.
COND_LIMIT = 1e12


@dataclass(frozen=True)
class StaticResponse:
    """The modal static solution: interface motions, modal coordinates, rigid motion and reactions.

    motions:   {interface: (ux, uy, uz, rx, ry, rz)} at the reference points, m and rad
    q:         (m,) modal coordinates
    rigid:     (6,) the frame's rigid translation (m) and small rotation (rad) about the origin
    reactions: [(interface, component, value)] of every held component, N or N·m
    cond:      condition number of the KKT matrix (the solve's error is about cond · ε)
    """

    motions: dict
    q: np.ndarray
    rigid: np.ndarray
    reactions: list
    cond: float


def _rigid_block(point) -> np.ndarray:
    """T_i: the motion (translation, rotation) at ``point`` of a small rigid motion (t, θ) about the origin."""
    T = np.eye(6)
    T[:3, 3:] = -skew(np.asarray(point, dtype=float))
    return T


def modal_static(data, supports, loads, *, source: str = "case") -> StaticResponse:
    """The linear static response of the reduced body ``data`` (a ModalData) held by ``supports``
    under ``loads`` (reference.case Support and LoadSpec records; loads as written, no time function).

    source names the input in errors (the case file).
    """
    names = sorted({k.split("/")[2] for k in data.datasets if k.startswith("/interfaces/")})
    for s in supports:
        if s.interface not in names:
            raise InputError(f"{source}: support of '{s.interface}': the modal data has no such interface "
                             f"(interfaces: {', '.join(names)})")
        if s.kind != "interface":
            raise InputError(f"{source}: support of '{s.interface}' is kind = \"dirichlet\" (every node of the patch "
                             "held), which a reduced body cannot represent; hold its motion instead: "
                             "kind = \"interface\" (the patch's rigid fit)")
    for ld in loads:
        if ld.interface not in names:
            raise InputError(f"{source}: load at '{ld.interface}': the modal data has no such interface "
                             f"(interfaces: {', '.join(names)})")
        if ld.follower:
            raise InputError(f"{source}: load at '{ld.interface}' is a follower load; a linear static solve takes "
                             "dead loads only")
    if not supports:
        raise InputError(f"{source}: no [[supports]]: a static solve needs the body held (a free body under "
                         "loads has no static solution)")
    K = np.asarray(data.datasets["/reduced/stiffness"], dtype=float)
    m = K.shape[0]
    rows = {n: np.hstack([_rigid_block(data.attrs[f"/interfaces/{n}"]["point"]),
                          np.asarray(data.datasets[f"/interfaces/{n}/motion"], dtype=float)]) for n in names}
    G = np.array([rows[s.interface][i] for s in supports for i in s.indices]).reshape(-1, 6 + m)
    f = np.zeros(6 + m)
    for ld in loads:
        f += rows[ld.interface].T @ np.asarray(ld.vector6, dtype=float)
    n = 6 + m + G.shape[0]
    A = np.zeros((n, n))
    A[6:6 + m, 6:6 + m] = 0.5 * (K + K.T)
    A[6 + m:, :6 + m] = G
    A[:6 + m, 6 + m:] = G.T
    # Scale the rows and columns (the support rows mix m and rad, K̃ is in (rad/s)²·kg-normalised units), so
    # that the condition number measures the supports' geometry, not the units.
    d = np.sqrt(np.maximum(np.abs(np.diag(A)), 0.0))
    d[d == 0.0] = 1.0
    scale = 1.0 / d
    As = A * scale[:, None] * scale[None, :]
    cond = float(np.linalg.cond(As))
    if not cond < COND_LIMIT:
        raise NumericalError(f"{source}: the supports leave the reduced body a mechanism or hold a motion twice "
                             f"(cond of the KKT matrix {cond:.1e}, limit {COND_LIMIT:.0e}); hold six independent "
                             "rigid motions (e.g. ux, uy, uz at one interface, and enough components elsewhere)")
    b = np.concatenate([f, np.zeros(G.shape[0])])
    x = scale * np.linalg.solve(As, scale * b)
    r, q, lam = x[:6], x[6:6 + m], x[6 + m:]
    motions = {name: rows[name] @ x[:6 + m] for name in names}
    reactions, k = [], 0
    for s in supports:
        for i in s.indices:
            reactions.append((s.interface, COMPONENTS[i], float(-lam[k])))
            k += 1
    return StaticResponse(motions, q, r, reactions, cond)
