"""Eigenmodes of one body as a ModeSet, in the frame the floating-frame formulation needs.

* **Free body, Buckens (mean-axis) frame** (``free=True, frame="buckens"``):
  K φ = ω² M φ with the six analytic rigid-body modes R deflated, so every
  elastic mode satisfies Rᵀ M φ = 0 — zero linear and angular momentum of the
  deformation, the mean-axis (Buckens) conditions. With ``rigid=True`` the six
  rigid modes come first as kind "rigid", M-orthonormal: translations
  e_i/√m and rotations about the principal axes a_k through the centre of mass,
  (a_k × (x − c))/√I_k (m: mass, c: centre of mass, I_k: principal moments).
* **Free body, clamped-interface (tangent) frame** (``free=True,
  frame="clamped"``, ``constraints`` = the frame interface's six columns of B):
  the eigenmodes of the body with the interface's rigid fit held, Bᵀφ = 0.
  Solved exactly, not by a penalty: the constrained eigenproblem
      K φ = ω² M φ + C μ,   Cᵀ φ = 0
  is solved by shift-and-invert Krylov–Schur whose operator is the
  *constrained* inverse y = (K − σM)⁻¹_C M x, i.e. the solution of
  (K − σM) y = M x − C λ, Cᵀ y = 0, from reference.algebra.constrained.ConstrainedSystem
  (one SPD factorisation of K − σM + γ C Cᵀ and an exact Schur step). That
  operator is M-self-adjoint on {Cᵀu = 0}, its range lies in that space, and
  its eigenvalues are 1/(ω² − σ) of the constrained problem. The residual
  check takes out the reaction C μ (least squares in C) and checks Cᵀφ.
* **Supported body** (``free=False``): K and M carry the Dirichlet supports;
  interface supports (Bᵀu = 0 rows, ``constraints``) are held exactly as above.

Non-convergence raises ConvergenceError naming how many pairs converged.
"""
from __future__ import annotations

import math
import time

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError
from reduction.eigen import (
    DEFAULT_OPTIONS,
    DEFAULT_SHIFT,
    RESIDUAL_LIMIT,
    RIGID_FREQUENCY_HZ,
    complete_cluster,
    solve_eigen,
    vecs_block,
)
from reduction.modeset import ModeSet
from reduction.rigid_modes import null_space_residuals, rigid_mode_vecs
from reference.algebra.block_lanczos import mat_times_block
from reference.algebra.constrained import ConstrainedInverse, ConstrainedSystem
from reference.algebra.eigen import EigenProblem, EigenSolver

FRAMES = ("buckens", "clamped")
# ||K r|| / (||K||_inf ||r||) above this: the analytic rigid modes are not K's null space.
NULL_SPACE_TOL = 1e-8
# max |RᵀMR − I| of the returned rigid modes (they are built exactly; this is round-off).
RIGID_ORTHONORMALITY_TOL = 1e-10
# Largest accepted |Cᵀφ| / (max_i ||c_i|| ||φ||) of a constrained mode.
CONSTRAINT_TOL = 1e-10


def rigid_body_modes(M: PETSc.Mat, coords: np.ndarray, *, K: PETSc.Mat | None = None) -> ModeSet:
    """The six rigid-body modes, M-orthonormal, about the centre of mass and the principal axes.

    coords: (n_owned_nodes, 3) coordinates (m) of this rank's displacement nodes in DOF order
            (reference.elasticity.ElasticBody.owned_node_coordinates()).
    K:      if given, the modes are checked to lie in its null space.
    Provenance holds mass (kg), centre_of_mass (m), principal_moments (kg m²), principal_axes (columns).
    """
    template = M.createVecRight()
    coords = _check_coords(coords, template)
    t = rigid_mode_vecs(template, coords)[:3]
    Mt = [M.createVecLeft() for _ in range(3)]
    for ti, mti in zip(t, Mt):
        M.mult(ti, mti)
    mass = t[0].dot(Mt[0])
    if not mass > 0.0:
        raise NumericalError(f"rigid modes: the body's mass tᵀMt = {mass:.3e} kg is not positive (is M assembled?)")
    x = template.duplicate()
    x.setArray(coords.reshape(-1))
    centre = np.array([mti.dot(x) for mti in Mt]) / mass   # ∫ρ x dV / m: exact, x is in the FE space
    rigid = rigid_mode_vecs(template, coords, centre)
    rot = rigid[3:]
    J = ModeSet(rot, ("rigid",) * 3, np.zeros(3), ("r",) * 3).project(M)
    moments, axes = np.linalg.eigh(0.5 * (J + J.T))
    if not moments.min() > 0.0:
        raise NumericalError(f"rigid modes: inertia tensor about the centre of mass is not positive definite "
                             f"(principal moments {moments})")
    vecs = []
    for ti in t:
        v = ti.copy()
        v.scale(1.0 / math.sqrt(mass))
        vecs.append(v)
    for k in range(3):
        v = template.duplicate()
        v.zeroEntries()
        v.maxpy((axes[:, k] / math.sqrt(moments[k])).tolist(), rot)
        vecs.append(v)
    names = ("rigid tx", "rigid ty", "rigid tz", "rigid r1", "rigid r2", "rigid r3")
    modes = ModeSet(vecs, ("rigid",) * 6, np.zeros(6), names, "mass",
                    {"mass": float(mass), "centre_of_mass": centre.tolist(),
                     "principal_moments": moments.tolist(), "principal_axes": axes.tolist()})
    err = np.abs(modes.project(M) - np.eye(6)).max()
    if not err < RIGID_ORTHONORMALITY_TOL:
        raise NumericalError(f"rigid modes not M-orthonormal: max |RᵀMR − I| = {err:.1e} "
                             f"(tol {RIGID_ORTHONORMALITY_TOL:.0e})")
    if K is not None:
        res = null_space_residuals(K, vecs)
        if not res.max() < NULL_SPACE_TOL:
            raise NumericalError(f"rigid-body modes are not in the stiffness null space: max ||K r||/(||K|| ||r||) = "
                                 f"{res.max():.2e} (tol {NULL_SPACE_TOL:.0e}); is K the free body's (no supports)?")
    return modes


def eigenmodes(K: PETSc.Mat, M: PETSc.Mat, n: int, *, free: bool, coords=None, frame: str = "buckens",
               constraints=(), rigid: bool = False, shift: float = DEFAULT_SHIFT, options: dict | None = None,
               prefix: str = "nomo_eigen_", progress=None, method: str | None = None,
               timings: dict | None = None) -> ModeSet:
    """The n lowest elastic eigenmodes, M-normalised, kind "eigen" (rigid modes first if ``rigid``).

    free:        True: K, M of the unsupported body; False: supported (Dirichlet rows in K, M, and/or
                 interface supports in ``constraints``).
    coords:      (n_owned_nodes, 3) node coordinates, m (needed for free bodies).
    frame:       free bodies: "buckens" (rigid modes deflated: mean axes) or "clamped" (Bᵀφ = 0 at the
                 frame interface whose columns are ``constraints``).
    constraints: PETSc Vecs c_i, modes satisfy c_iᵀφ = 0 exactly (interface supports, the clamped frame).
    rigid:       free bodies: prepend the six M-orthonormal rigid-body modes (kind "rigid").
    options:     SLEPc/PETSc options under ``prefix`` (reduction.eigen.DEFAULT_OPTIONS).
    method:      reduction.eigen's method ("krylovschur", "block"; None: reduction.eigen.DEFAULT_METHOD, the
                 block method, for a free body in the Buckens frame, SLEPc for a supported one); the
                 constrained problems use SLEPc.
    timings:     a dict that receives the seconds of the phases ("rigid modes", reduction.eigen.solve_eigen's
                 phases, "normalisation"; the constrained solves: "solve"), or None.
    """
    if frame not in FRAMES:
        raise InputError(f"eigenmodes: frame = {frame!r} must be one of {', '.join(FRAMES)}")
    constraints = list(constraints)
    if free and frame == "buckens" and constraints:
        raise InputError("eigenmodes: a free body in the Buckens frame takes no `constraints` "
                         "(give frame='clamped' to hold an interface, or free=False for a supported body)")
    if free and frame == "clamped" and not constraints:
        raise InputError("eigenmodes: frame='clamped' needs `constraints`, the frame interface's six columns "
                         "(e.g. constraints=interfaces['p1'].columns)")
    if (free or rigid) and coords is None:
        raise InputError("eigenmodes: a free body needs `coords`, the owned node coordinates "
                         "(coords=eb.owned_node_coordinates())")
    if rigid and not free:
        raise InputError("eigenmodes: rigid=True is for free bodies (a supported body has no rigid modes)")
    seconds = timings if timings is not None else {}
    t = time.perf_counter()
    rig = rigid_body_modes(M, coords, K=K) if free else None
    seconds["rigid modes"] = time.perf_counter() - t
    what = ("free, Buckens frame" if frame == "buckens" else "free, clamped-interface frame") if free else "supported"
    if progress:
        progress(f"eigenmodes: {n} modes, {what}, {len(constraints)} constraint rows")
    if constraints:
        t = time.perf_counter()
        lam, vecs, res, its, nconv = _solve_constrained(K, M, n, constraints, shift, options, prefix, progress)
        seconds["solve"] = time.perf_counter() - t
        mass_vectors = None
    else:
        r = solve_eigen(K, M, n, deflation=rig.vectors if free else (), shift=shift, options=options,
                        prefix=prefix, progress=progress, method=method, coords=coords, timings=seconds)
        lam, vecs, res, its, nconv = r.eigenvalues, r.vectors, r.residuals, r.iterations, r.n_converged
        used, mass_vectors = r.method, r.mass_vectors
    t = time.perf_counter()
    _mass_normalise(M, vecs, rig if free and frame == "buckens" else None, mass_vectors)
    seconds["normalisation"] = time.perf_counter() - t
    freqs = np.sign(lam) * np.sqrt(np.abs(lam)) / (2.0 * math.pi)
    if freqs[0] < RIGID_FREQUENCY_HZ:
        raise NumericalError(f"eigenmodes ({what}): lowest frequency {freqs[0]:.3g} Hz is below "
                             f"{RIGID_FREQUENCY_HZ * 1e3:.0f} mHz — a mechanism (unconnected volumes, too few "
                             "supports or constraints)")
    prov = {"eigen": {"frame": frame if free else "supported", "n_constraints": len(constraints),
                      "shift": shift, "prefix": prefix, "options": {**DEFAULT_OPTIONS, **(options or {})},
                      "method": "krylovschur" if constraints else used,
                      "iterations": int(its), "n_converged": int(nconv), "max_residual": float(np.max(res))}}
    modes = ModeSet(vecs, ("eigen",) * len(vecs), freqs, tuple(f"eigen {i + 1}" for i in range(len(vecs))),
                    "mass", prov)
    if rigid:
        modes = ModeSet(rig.vectors + modes.vectors, rig.kinds + modes.kinds,
                        np.concatenate([rig.frequencies_hz, modes.frequencies_hz]), rig.generators + modes.generators,
                        "mass", {**prov, "rigid": rig.provenance})
    return modes


def _mass_normalise(M: PETSc.Mat, vecs: list, rig: ModeSet | None, mass_vectors=None) -> None:
    """Scale each Vec of ``vecs`` to φᵀMφ = 1 (SLEPc's B-normalisation, made explicit), in place; with ``rig``
    (the Buckens frame) first project the rigid modes out, φ ← φ − R Rᵀ M φ.

    Deflation leaves RᵀMφ at the solver's accuracy (~1e-7 measured on a 1.6k-DOF bar), not round-off; the
    mean-axis conditions are imposed exactly by the projection (K R = 0, so the eigen residual does not change).
    M is multiplied with all vectors as one block (2 products per mode one by one took 2.5 s for 20 modes
    on the 156k-DOF panel, the block 0.3 s). ``mass_vectors``: M φ where the solver has them (the block
    method's kept products), else None (one block product here).
    """
    if not vecs:
        return
    X = vecs_block(vecs)
    MX = mat_times_block(M, X) if mass_vectors is None else np.array(mass_vectors, dtype=float)
    mpi = M.getComm().tompi4py()
    if rig is not None:
        R = rig.local_array()
        c = mpi.allreduce(R.T @ MX)                 # RᵀMφ, (6, m)
        X -= R @ c
        MX -= mat_times_block(M, R) @ c
    X /= np.sqrt(mpi.allreduce(np.einsum("ij,ij->j", X, MX)))
    for v, x in zip(vecs, X.T):
        v.setArray(x)


def _solve_constrained(K, M, n, C, shift, options, prefix, progress):
    if int(n) != n or n < 1:
        raise InputError(f"number of modes n = {n!r}: must be a whole number >= 1 (--n)")
    n = int(n)
    A = K.duplicate(copy=True)
    A.axpy(-shift, M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    system = ConstrainedSystem(A, C, prefix=prefix + "constrained_")
    # The ST's linear solve is ours (PC python); only the EPS settings apply.
    merged = {k: v for k, v in {**DEFAULT_OPTIONS, **(options or {})}.items() if not k.startswith("st_")}
    # The ST's shell matrix and our PC replace the factorisation of K − σM (it is never formed).
    problem = EigenProblem(K, M, problem_type="GHEP", which="target_real", target=shift, shift=shift,
                           transform="sinvert", inverse=ConstrainedInverse(system), mat_mode="shell")
    solver = None
    try:
        solver = EigenSolver(problem, n, prefix=prefix, defaults=merged, progress=progress,
                             label="eigen (constrained)", hint=f"raise -{prefix}eps_max_it or check the constraints")
        solution = solver.solve()
        its, nconv, tol = solution.iterations, solution.n_converged, solution.tol
        pairs = sorted(((pair.value.real, pair.vector) for pair in solution.pairs), key=lambda p: p[0])
        pairs = pairs[:complete_cluster([p[0] for p in pairs], n)]      # a repeated n-th eigenvalue: all of it
    finally:
        if solver is not None:
            solver.destroy()
        system.destroy()
        A.destroy()
    # Residual of the constrained problem: K x − λ M x = C μ for the exact pair; take out the
    # best μ (least squares in C) and measure what is left, relative as SLEPc does.
    CtC = np.array([[ci.dot(cj) for cj in C] for ci in C])
    c_norm = max(ci.norm() for ci in C)
    residuals, worst_c = [], 0.0
    r = K.createVecLeft()
    mx = M.createVecLeft()
    for lam, x in pairs:
        K.mult(x, r)
        M.mult(x, mx)
        r.axpy(-lam, mx)
        mu = np.linalg.solve(CtC, np.array([ci.dot(r) for ci in C]))
        r.maxpy((-mu).tolist(), C)
        residuals.append(r.norm() / (abs(lam) * x.norm()))
        worst_c = max(worst_c, max(abs(ci.dot(x)) for ci in C) / (c_norm * x.norm()))
    residuals = np.array(residuals)
    limit = max(100.0 * tol, RESIDUAL_LIMIT)
    if not residuals.max() <= limit:
        raise NumericalError(f"constrained eigenpairs fail their residual check: max relative residual "
                             f"{residuals.max():.3e} (limit {limit:.1e})")
    if not worst_c <= CONSTRAINT_TOL:
        raise NumericalError(f"constrained eigenmodes violate their constraints: max |Cᵀφ|/(|c| |φ|) = "
                             f"{worst_c:.1e} (tol {CONSTRAINT_TOL:.0e})")
    return np.array([p[0] for p in pairs]), [p[1] for p in pairs], residuals, its, nconv


def _check_coords(coords, template: PETSc.Vec) -> np.ndarray:
    coords = np.asarray(coords, dtype=float)
    if coords.ndim != 2 or coords.shape[1] != 3 or 3 * coords.shape[0] != template.getLocalSize():
        raise InputError(f"coords: shape {coords.shape} does not match the {template.getLocalSize()} owned DOFs "
                         "(pass eb.owned_node_coordinates(): (n_owned_nodes, 3), DOF order)")
    return coords
