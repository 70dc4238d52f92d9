"""Model A: linear static K u = f, supports as Dirichlet patches or exact Bᵀu constraints."""
from __future__ import annotations

import numpy as np

from reference.model import ReferenceModel
from reference.results import AnalysisResult


def solve(model: ReferenceModel, f=None, K=None):
    """(u, reactions λ) for load f (default: the case's loads, time functions not applied)."""
    f = model.load_vector() if f is None else f
    system = model.constrained_system(K)
    try:
        return system.solve(f)
    finally:
        system.destroy()


def run(model: ReferenceModel, progress=None) -> AnalysisResult:
    """Linear static solution K u = f of ``model``'s case (loads as written, time functions not applied).

    One step: the interface motions Bᵀu; the constraint reactions and the relative residual in the summary.
    """
    if progress:
        progress(f"linear static: {model.n_dofs} DOFs, {len(model.constraint_vecs)} interface constraints")
    f = model.load_vector()
    u, lam = solve(model, f)
    hist = {name: iface.motion(u)[None, :] for name, iface in model.interfaces.items()}
    return AnalysisResult("linear_static", np.array([1.0]), "load_factor", hist,
                          summary={"constraint_reactions": lam.tolist(), "residual": residual(model, u, lam, f)})


def residual(model: ReferenceModel, u, lam, f) -> float:
    """‖K u + C λ − f‖ / ‖f‖ on the free DOFs: the direct solve's backward error, reported (0 without load).

    A badly conditioned K (stiffness contrast, flat cells) shows here before it shows in the answer.
    """
    r = model.K.createVecLeft()
    model.K.mult(u, r)
    r.axpy(-1.0, f)
    for lj, c in zip(lam, model.constraint_vecs):
        r.axpy(float(lj), c)
    model.zero_dirichlet(r)
    fn = f.norm()
    return float(r.norm() / fn) if fn > 0 else 0.0
