"""Static modes (supported bodies) and inertia-relief modes (free bodies) for unit loads.

* **Static mode** of load p (ω₀ = 0 of the frequency response): K u = p with
  the body's supports — Dirichlet rows already in K, interface supports
  Cᵀu = 0 held exactly by reference.algebra.constrained.ConstrainedSystem (one SPD
  factorisation of K + γCCᵀ, an exact Schur step for the reactions). A load
  acting on a supported component goes straight into the support and its
  static mode is zero; orthogonalise drops it.
* **Inertia-relief mode** of load p on a free body: with R the six
  M-orthonormal rigid-body modes, the load is balanced by its rigid-body
  inertia, p_IR = (I − M R Rᵀ) p (self-equilibrated: Rᵀ p_IR = 0), and u
  solves K u = p_IR with Rᵀ M u = 0. Computed exactly as: hold any six
  nodal DOFs that fix the rigid motions (a statically determinate 3-2-1
  support chosen by pivoted QR of Rᵀ, so the 6×6 block of R on them is well
  conditioned); a self-equilibrated load gives zero reactions there
  (checked), so K u = p_IR holds, and u − R Rᵀ M u is the M-orthogonal
  solution. Six sparse unit-vector constraints instead of the constraint
  vectors M r_i, whose γ (MR)(MR)ᵀ would be a dense N×N matrix.

All loads of a call are solved on one factorisation as one block
(reduction.block_solve).
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from core.errors import InputError, NumericalError
from reduction.block_solve import DEFAULT_METHOD, solve_block
from reduction.eigenmodes import rigid_body_modes
from reduction.modeset import ModeSet
from reference.algebra.constrained import RELIEF_REACTION_TOL, ConstrainedSystem, unit_vectors
from reference.algebra.constrained import determinate_support_dofs as _support_dofs


def constrained_block_solve(system: ConstrainedSystem, rhs: list, method: str = DEFAULT_METHOD):
    """([u_j], Λ): K u_j = f_j − C λ_j, Cᵀu_j = 0 for every f_j on the system's one factorisation.

    Λ: (len(rhs), n_constraints) reactions.
    """
    Y = solve_block(system.solver.ksp, rhs, method)
    k = system.n_constraints
    lam = np.zeros((len(Y), k))
    if k:
        for j, y in enumerate(Y):
            lam[j] = np.linalg.solve(system.S, np.array([c.dot(y) for c in system.C]))
            y.maxpy((-lam[j]).tolist(), system.Z)
    return Y, lam


def _check_loads(loads) -> tuple[list[str], list]:
    loads = list(loads)
    if not loads:
        raise InputError("unit loads: none given (reduction.unit_loads.unit_loads(interfaces, components))")
    for item in loads:
        if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], PETSc.Vec)):
            raise InputError(f"unit loads: expected (name, PETSc.Vec) pairs, got {type(item).__name__} "
                             "(reduction.unit_loads.unit_loads builds them)")
    return [str(n) for n, _ in loads], [v for _, v in loads]


def static_modes(K: PETSc.Mat, loads, *, constraints=(), method: str = DEFAULT_METHOD,
                 prefix: str = "nomo_static_", options: dict | None = None, progress=None) -> ModeSet:
    """Static modes (kind "static", m/N or rad/N·m per unit load) of a supported body.

    K: stiffness with the Dirichlet supports; constraints: interface-support Vecs (Bᵀu rows).
    loads: [(name, Vec)].
    """
    names, vecs = _check_loads(loads)
    if progress:
        progress(f"static modes: {len(vecs)} unit loads, {len(list(constraints))} constraint rows, one factorisation")
    system = ConstrainedSystem(K, list(constraints), prefix=prefix, options=options)
    try:
        U, _ = constrained_block_solve(system, vecs, method)
        nfact = system.solver.n_factorisations
    finally:
        system.destroy()
    prov = {"static": {"n_loads": len(vecs), "n_constraints": len(list(constraints)), "factorisations": nfact,
                       "block_method": method}}
    return ModeSet(U, ("static",) * len(U), np.full(len(U), np.nan), tuple(f"static {n}" for n in names),
                   "none", prov)


def determinate_support_dofs(rigid: ModeSet) -> list[int]:
    """Six global DOFs on which the rigid-body modes are independent (a 3-2-1 support), same on every rank
    (reference.algebra.constrained.determinate_support_dofs)."""
    return _support_dofs(list(rigid.vectors))


def inertia_relief_modes(K: PETSc.Mat, M: PETSc.Mat, loads, *, coords=None, rigid: ModeSet | None = None,
                         method: str = DEFAULT_METHOD, prefix: str = "nomo_relief_", options: dict | None = None,
                         progress=None) -> ModeSet:
    """Inertia-relief modes (kind "inertia_relief") of a free body: K u = (I − MRRᵀ) p, RᵀMu = 0.

    coords: owned node coordinates (to build R) unless ``rigid`` (M-orthonormal rigid modes) is given.
    """
    names, vecs = _check_loads(loads)
    if rigid is None:
        if coords is None:
            raise InputError("inertia-relief modes need `coords` (eb.owned_node_coordinates()) or `rigid`")
        rigid = rigid_body_modes(M, coords, K=K)
    R = list(rigid.vectors)
    relieved = []
    for p in vecs:
        f = p.copy()
        mr = M.createVecLeft()
        for r in R:   # p − M R Rᵀ p, one rigid mode at a time (R is M-orthonormal)
            M.mult(r, mr)
            f.axpy(-r.dot(p), mr)
        relieved.append(f)
    dofs = determinate_support_dofs(rigid)
    C = unit_vectors(K.createVecRight(), dofs)
    if progress:
        progress(f"inertia-relief modes: {len(vecs)} unit loads, 3-2-1 support at DOFs {dofs}, one factorisation")
    system = ConstrainedSystem(K, C, prefix=prefix, options=options)
    try:
        U, lam = constrained_block_solve(system, relieved, method)
        nfact = system.solver.n_factorisations
    finally:
        system.destroy()
    worst = max(float(np.abs(lam[j]).max()) / p.norm(PETSc.NormType.NORM_1) for j, p in enumerate(vecs))
    if not worst < RELIEF_REACTION_TOL:
        raise NumericalError(f"inertia relief: the relieved loads are not self-equilibrated: max reaction / ||p||_1 = "
                             f"{worst:.1e} (tol {RELIEF_REACTION_TOL:.0e}); are the rigid modes those of this M?")
    mu = M.createVecLeft()
    for u in U:
        M.mult(u, mu)
        u.maxpy((-rigid.dot(mu)).tolist(), R)
    prov = {"inertia_relief": {"n_loads": len(vecs), "support_dofs": dofs, "factorisations": nfact,
                               "block_method": method, "max_relative_reaction": worst}}
    return ModeSet(U, ("inertia_relief",) * len(U), np.full(len(U), np.nan),
                   tuple(f"inertia relief {n}" for n in names), "none", prov)
