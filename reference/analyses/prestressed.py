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

Near the buckling load the stiffened solve still succeeds, but its answer grows as
1/(1 − r) with r = the load over the critical load (measured on the 1 m Euler column: a
115.6 m tip deflection at r = 0.999999, the side deflection amplified 98.6× at r = 0.99),
far outside the small-deformation theory of model B. So the Sturm count of K + K_geo(σ₀)/0.9
(one more factorisation) tells whether r > ``WARN_RATIO`` = 0.9; if so, the critical factor
is computed (reference.analyses.buckling.solve_buckling) and r reported: a
:class:`~core.errors.NumericalWarning` with r and the amplification 1/(1 − r) for
0.9 < r < 1 − ``AT_CRITICAL``, a NumericalError at or above the critical load (within
AT_CRITICAL = 0.1 %, below the discretisation error of the critical load itself, the model
cannot tell the load from the critical one). Summary ``critical_load_ratio``: r, or None
where r ≤ 0.9 (not computed).

Summary keys: ``linear_interfaces`` (model A motions, same layout as
``interfaces``), ``prestress_scale``, ``work`` and ``linear_work`` (fᵀu, fᵀu₀, J),
``negative_eigenvalues`` (0), ``constraint_reactions``.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from core.errors import InputError, NumericalError, NumericalWarning
from reference.geometric_stiffness import GeometricStiffness, stiffened
from reference.model import ReferenceModel
from reference.results import AnalysisResult

OPTIONS = ("prestress_scale",)
WARN_RATIO = 0.9
AT_CRITICAL = 1e-3


def check_options(case) -> float:
    """The prestress scale of the case's [analysis] options; an unknown key or a bad value is an InputError."""
    opts = case.options
    for key in opts:
        if key not in OPTIONS:
            raise InputError(f"{case.source}: [analysis] {key} is not an option of 'prestressed' "
                             f"(options: {', '.join(OPTIONS)})")
    s = opts.get("prestress_scale", 1.0)
    if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s):
        raise InputError(f"{case.source}: [analysis] prestress_scale = {s!r} must be a finite number "
                         "(the factor on the linear stress σ₀; 1 = the case's loads)")
    return float(s)


def critical_load_ratio(model: ReferenceModel, linear, Kg, progress=None) -> float | None:
    """r = the prestress over the critical (first buckling) load, when r > WARN_RATIO; else None.

    linear: the ConstrainedSystem of K; Kg: K_geo(σ₀) of the scaled prestress. Warns for
    WARN_RATIO < r < 1 − AT_CRITICAL (the caller raises above, module docstring).
    """
    from reference.analyses.buckling import count_below, solve_buckling

    src = model.case.source
    if count_below(model.K, Kg, model.constraint_vecs, 1.0 / WARN_RATIO) == 0:
        return None
    modes = solve_buckling(model.K, Kg, linear, model.eb.V, 1, sturm_check=False, progress=progress)
    if not modes.factors:
        raise NumericalError(f"{src}: the Sturm count finds a buckling factor below {1.0 / WARN_RATIO:.4g} of the "
                             "prestress, which the eigensolver missed; run type = \"buckling\" to see the factors")
    ratio = 1.0 / modes.factors[0]
    if ratio >= 1.0 - AT_CRITICAL:
        return ratio              # run() raises, with the inertia count where the load is above critical
    msg = (f"{src}: the prestress is {ratio:.4g} of the critical (first buckling) load (above {WARN_RATIO:g}): "
           f"model B amplifies the deflection along the buckling mode by about 1/(1 − {ratio:.4g}) = "
           f"{1.0 / (1.0 - ratio):.3g}, beyond small-deformation theory; lower the loads, or use "
           "type = \"nonlinear_static\"")
    if model.comm.rank == 0:
        warnings.warn(msg, NumericalWarning, stacklevel=3)
    if progress:
        progress("warning: " + msg)
    return ratio


def run(model: ReferenceModel, progress=None) -> AnalysisResult:
    """Model B static solve (K + K_geo(σ₀)) u = f of ``model``'s case, beside the linear u₀.

    NumericalError when K + K_geo(σ₀) is not positive definite on the supported subspace (the
    prestress is above the first buckling load).
    """
    scale = check_options(model.case)
    f = model.load_vector()  # static: loads as written, time functions not applied
    if progress:
        progress(f"prestressed: {model.n_dofs} DOFs, {len(model.constraint_vecs)} interface constraints, "
                 f"prestress_scale = {scale:g}")
    linear = model.constrained_system()
    try:
        u0, lam0 = linear.solve(f)
        if progress:
            progress("prestressed: linear solution done, assembling K_geo(σ₀)")
        Kg = GeometricStiffness(model.eb, model.dirichlet).assemble(u0, scale)
        ratio = critical_load_ratio(model, linear, Kg, progress)
    finally:
        linear.destroy()
    Ks = stiffened(model.K, Kg)
    system = model.constrained_system(Ks, prefix="nomo_prestressed_")
    try:
        n_neg = system.negative_eigenvalues()
        of = "" if ratio is None else f" ({ratio:.7g} of the critical load)"
        if n_neg:
            raise NumericalError(
                f"{model.case.source}: K + K_geo(σ₀) has {n_neg} negative eigenvalue(s) on the supported "
                f"subspace: the prestress (prestress_scale = {scale:g}){of} is above the first buckling load, where "
                "model B has no equilibrium; lower the loads or prestress_scale (type = \"buckling\" gives the "
                "critical factor)")
        if ratio is not None and ratio >= 1.0 - AT_CRITICAL:
            raise NumericalError(
                f"{model.case.source}: the prestress (prestress_scale = {scale:g}) is {ratio:.7g} of the critical "
                f"(first buckling) load — at it to within {AT_CRITICAL:.1%}, closer than the model knows the "
                "critical load; model B's stiffened solve has no meaningful equilibrium there (its deflection grows "
                f"as 1/(1 − ratio)); lower the loads or prestress_scale to below {1.0 - AT_CRITICAL:g} of the "
                "critical load (type = \"buckling\" gives it), or follow the path with type = \"nonlinear_static\"")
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
        "critical_load_ratio": ratio,
        "constraint_reactions": lam.tolist(),
        "linear_constraint_reactions": lam0.tolist(),
    }
    if progress:
        progress(f"prestressed: fᵀu / fᵀu₀ = {work / work0 if work0 else float('nan'):.6g}")
    Kg.destroy()
    Ks.destroy()
    return AnalysisResult("prestressed", np.array([1.0]), "load_factor", hist, summary=summary)
