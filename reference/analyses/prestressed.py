"""Model B, static: the stiffened solve (K + K_geo(σ₀)) u = f.

σ₀ = σ(s·u₀) is the linear-elastic stress of the model-A solution u₀ for the
case's loads (at t = 0), s = option ``prestress_scale`` (default 1): the
paper's model B for load cases 1–3. The load is the same f, so u differs from
u₀ only through the geometric stiffness: tension stiffens, compression
softens. Supports: Dirichlet patches and exact Bᵀu constraints, as model A.

A stiffened matrix that is not positive definite on the supported subspace
means the prestress exceeds the first buckling load; model B has no meaning
there, so this raises NumericalError with the count of negative eigenvalues
(from the factorisation's inertia, :meth:`reference.algebra.constrained.ConstrainedSystem.negative_eigenvalues`).

Summary keys: ``linear_interfaces`` (model A motions, same layout as
``interfaces``), ``prestress_scale``, ``work`` and ``linear_work`` (fᵀu, fᵀu₀, J),
``negative_eigenvalues`` (0), ``constraint_reactions``.
"""
from __future__ import annotations

import math

import numpy as np

from core.errors import InputError, NumericalError
from reference.geometric_stiffness import GeometricStiffness, stiffened
from reference.model import ReferenceModel
from reference.results import AnalysisResult

OPTIONS = ("prestress_scale",)


def _check_options(model: ReferenceModel) -> float:
    opts = model.case.options
    for key in opts:
        if key not in OPTIONS:
            raise InputError(f"{model.case.source}: [analysis] {key} is not an option of 'prestressed' "
                             f"(options: {', '.join(OPTIONS)})")
    s = opts.get("prestress_scale", 1.0)
    if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s):
        raise InputError(f"{model.case.source}: [analysis] prestress_scale = {s!r} must be a finite number "
                         "(the factor on the linear stress σ₀; 1 = the case's loads)")
    return float(s)


def run(model: ReferenceModel, progress=None) -> AnalysisResult:
    """Model B static solve (K + K_geo(σ₀)) u = f of ``model``'s case, beside the linear u₀.

    NumericalError when K + K_geo(σ₀) is not positive definite on the supported subspace (the
    prestress is above the first buckling load).
    """
    scale = _check_options(model)
    f = model.load_vector()  # static: loads as written, time functions not applied
    if progress:
        progress(f"prestressed: {model.n_dofs} DOFs, {len(model.constraint_vecs)} interface constraints, "
                 f"prestress_scale = {scale:g}")
    linear = model.constrained_system()
    try:
        u0, lam0 = linear.solve(f)
    finally:
        linear.destroy()
    if progress:
        progress("prestressed: linear solution done, assembling K_geo(σ₀)")
    Kg = GeometricStiffness(model.eb, model.dirichlet).assemble(u0, scale)
    Ks = stiffened(model.K, Kg)
    system = model.constrained_system(Ks, prefix="nomo_prestressed_")
    try:
        n_neg = system.negative_eigenvalues()
        if n_neg:
            raise NumericalError(
                f"{model.case.source}: K + K_geo(σ₀) has {n_neg} negative eigenvalue(s) on the supported "
                f"subspace: the prestress (prestress_scale = {scale:g}) is above the first buckling load, where "
                "model B has no equilibrium; lower the loads or prestress_scale (type = \"buckling\" gives the "
                "critical factor)")
        u, lam = system.solve(f)
    finally:
        system.destroy()
    work, work0 = f.dot(u), f.dot(u0)
    hist = {name: iface.motion(u)[None, :] for name, iface in model.interfaces.items()}
    summary = {
        "prestress_scale": scale,
        "linear_interfaces": model.interface_motions(u0),
        "work": float(work),
        "linear_work": float(work0),
        "negative_eigenvalues": n_neg,
        "constraint_reactions": lam.tolist(),
        "linear_constraint_reactions": lam0.tolist(),
    }
    if progress:
        progress(f"prestressed: fᵀu / fᵀu₀ = {work / work0 if work0 else float('nan'):.6g}")
    Kg.destroy()
    Ks.destroy()
    return AnalysisResult("prestressed", np.array([1.0]), "load_factor", hist, summary=summary)
