"""Unit geometric stiffness matrices: K_geo(t) = Σ_j L_j(t) K̂_geo,j.

K_geo(σ₀) is linear in σ₀ and, for linear statics, σ₀ is linear in the load,
so the geometric stiffness of any load history is a sum of matrices computed
once, each for a unit load case j (paper eq. 21; reduction projects them,
a simulation sums them with the current loads L_j(t)):

* interface loads: ``<interface>.Fx`` ... ``<interface>.Mz`` — a unit force
  (N) or moment (N·m) at the interface's reference point (one column of B);
* inertia loads of the body frame, the body force density b = −ρ a(x) with
  a(x) = a₀ + α × x + ω × (ω × x), x from the mesh origin (the body frame):
  ``a_x, a_y, a_z`` (a₀ = e_i, m/s²), ``alpha_x, alpha_y, alpha_z`` (α = e_i,
  rad/s²) and the six products ω_iω_j, ``omega_xx, omega_xy, omega_xz,
  omega_yy, omega_yz, omega_zz`` (rad²/s²): ω × (ω × x) = (ωωᵀ − ωᵀω I) x, so
  the case ω_iω_j has a(x) = (e_ieⱼᵀ + e_jeᵢᵀ) x for i ≠ j and (e_ieᵢᵀ − I) x
  for i = j, and K_geo(ω) = Σ_{i≤j} ω_iω_j K̂_ij.

The stress state of a case is σ(u_j) of a linear static solution u_j:

* supported body (the case has supports): K u_j = f_j with the supports
  (Dirichlet and exact Bᵀu constraints), reactions at the supports;
* free body (no supports; ``build_model(case, comm, allow_free=True)``): inertia
  relief. With R the six rigid-body modes (translations e_i, rotations
  e_i × x about the origin) the load is balanced by the rigid-body inertia,
  f_IR = f − M R (RᵀMR)⁻¹ Rᵀ f (self-equilibrated: Rᵀf_IR = 0, zero resultant
  force and moment), and u_j is the solution M-orthogonal to the rigid
  modes, Rᵀ M u_j = 0, through ConstrainedSystem(K, [M r_i]) (K + γ MR RᵀM is
  positive definite; the multipliers vanish because f_IR is balanced — both
  are checked). A rigid acceleration is pure rigid-body inertia (−ρa₀ = −M r
  and −ρ α × x = −M (α × x) lie in range(MR)), so for a free body the
  a_* and alpha_* cases relieve to zero load and K̂ = 0: their inertia is
  already in the relieved interface loads. The ω products keep their
  self-equilibrated centrifugal part (the rotating-blade stiffening).

Units of K̂: K_geo (N/m) per unit load: 1/m per N, 1/m² per N·m... stored as
the ``unit`` of each case (N, N*m, m/s^2, rad/s^2, rad^2/s^2).

File layout (HDF5, schema ``nomo-unit-kgeo/1``), written by rank 0 after a
gather, global DOF numbering of the run that wrote it:

    /                      attrs: schema, n_dofs, support ("supported" | "inertia_relief"),
                           dof_ordering, units, case (TOML text, if any)
    /dof_coordinates       (n_nodes, 3) coordinates (m) of the displacement nodes; DOF 3·i + c is
                           component c (x, y, z) of node i — the PETSc global order of that run
    /cases/<name>/data, indices, indptr   CSR of K̂ (n_dofs × n_dofs), scipy.sparse layout
    /cases/<name>          attrs: kind ("interface" | "inertia"), interface, component, a0 (3),
                           A (3×3: a(x) = a0 + A x), unit

The global numbering depends on the partition (number of ranks): a reader
with another partition maps DOFs through /dof_coordinates (:func:`dof_permutation`).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from core.console import Meter, MeterLine
from core.errors import InputError, NumericalError
from core.files import atomic_file
from core.parallel import run_on_root
from reference import dolfinx_compat as dfx
from reference.algebra.constrained import RELIEF_REACTION_TOL, ConstrainedSystem, determinate_support_dofs, unit_vectors
from reference.components import LOAD_COMPONENTS, skew
from reference.geometric_stiffness import GeometricStiffness
from reference.inertia_forms import BodyLoad
from reference.model import ReferenceModel

SCHEMA = "nomo-unit-kgeo/1"
# A relieved load below this fraction of the load (‖·‖₁) is round-off of M r for a rigid field r (the
# summation error of M's rows, ~1e-15 relative); a load with any deformation leaves O(1) of itself.
RIGID_LOAD_TOL = 1e-12
_AXES = "xyz"
OMEGA_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclass(frozen=True)
class UnitLoad:
    """One unit load case: an interface load component, or a body-frame inertia load a(x) = a0 + A x."""

    name: str
    kind: str                                  # "interface" | "inertia"
    interface: str | None = None
    component: int | None = None               # 0..5: Fx, Fy, Fz, Mx, My, Mz
    a0: tuple = (0.0, 0.0, 0.0)                # m/s² per unit load
    A: tuple = field(default=((0.0,) * 3,) * 3)  # 1/s² per unit load
    unit: str = "N"


def inertia_loads() -> list[UnitLoad]:
    """The 12 inertia cases: a_x..a_z, alpha_x..alpha_z, omega_xx, omega_xy, omega_xz, omega_yy, omega_yz, omega_zz."""
    out = []
    zero = np.zeros((3, 3))
    for i in range(3):
        out.append(UnitLoad(f"a_{_AXES[i]}", "inertia", a0=tuple(np.eye(3)[i]), A=_t(zero), unit="m/s^2"))
    for i in range(3):
        out.append(UnitLoad(f"alpha_{_AXES[i]}", "inertia", A=_t(skew(np.eye(3)[i])), unit="rad/s^2"))
    for i, j in OMEGA_PAIRS:
        E = np.outer(np.eye(3)[i], np.eye(3)[j])
        A = E + E.T if i != j else E - np.eye(3)
        out.append(UnitLoad(f"omega_{_AXES[i]}{_AXES[j]}", "inertia", A=_t(A), unit="rad^2/s^2"))
    return out


def interface_loads(model: ReferenceModel, names=None) -> list[UnitLoad]:
    """Six cases per interface (default: all of the model's, in case order): <name>.Fx ... <name>.Mz."""
    names = list(model.interfaces) if names is None else list(names)
    for n in names:
        if n not in model.interfaces:
            raise InputError(f"unit geometric stiffness: interface '{n}' is not defined "
                             f"(interfaces: {', '.join(model.interfaces) or 'none'})")
    return [UnitLoad(f"{n}.{c}", "interface", n, k, unit="N" if k < 3 else "N*m")
            for n in names for k, c in enumerate(LOAD_COMPONENTS)]


def unit_load(model: ReferenceModel, name: str) -> UnitLoad:
    """The case called ``name`` ("tip.Fz", "omega_xy", ...)."""
    for case in inertia_loads():
        if case.name == name:
            return case
    iface, sep, comp = name.partition(".")
    if sep and comp in LOAD_COMPONENTS and iface in model.interfaces:
        return interface_loads(model, [iface])[LOAD_COMPONENTS.index(comp)]
    raise InputError(f"unit load case '{name}' is unknown: give <interface>.<Fx|Fy|Fz|Mx|My|Mz> "
                     f"(interfaces: {', '.join(model.interfaces) or 'none'}) or one of "
                     f"{', '.join(c.name for c in inertia_loads())}")


def _t(a) -> tuple:
    return tuple(tuple(float(v) for v in row) for row in np.asarray(a))


class UnitLoadSolver:
    """Nodal loads and linear stress states of unit load cases for one model (one factorisation).

    ``free``: inertia relief (default: the model has no supports). A model
    with supports cannot be relieved (its K has Dirichlet rows, its
    supports take the load): InputError.
    """

    def __init__(self, model: ReferenceModel, free: bool | None = None, progress=None):
        has_supports = bool(model.case.supports)
        free = (not has_supports) if free is None else bool(free)
        if free and has_supports:
            raise InputError(f"{model.case.source}: inertia relief is for a free body, but the case has "
                             f"{len(model.case.supports)} support(s); remove [[supports]] (build_model(..., "
                             "allow_free=True)) or use the supported solve (free = False)")
        if not free and not has_supports:
            raise InputError(f"{model.case.source}: the body has no supports, so unit load cases need inertia "
                             "relief (free = True, the default for a free body)")
        self.model, self.free = model, free
        eb = model.eb
        # −ρ (a0 + A x)·v has degree p + 1 on affine cells (x linear, v of degree p): exact, and the same
        # numbers as M applied to the rigid field a0 + A x (that is what makes a rigid acceleration relieve to 0).
        self._body_load = BodyLoad(eb)
        if free:
            self.R = _rigid_modes(eb)
            self.MR = []
            for r in self.R:
                y = model.M.createVecLeft()
                model.M.mult(r, y)
                self.MR.append(y)
            self.RtMR = np.array([[ri.dot(mj) for mj in self.MR] for ri in self.R])
            # a 3-2-1 support (six sparse unit-vector constraints) instead of the dense constraint vectors M r_i;
            # the relieved load is balanced, so its reactions vanish and u − R(RᵀMR)⁻¹RᵀMu is the solution
            # with RᵀMu = 0 (reduction/static_modes.py does the same for inertia-relief modes)
            self.support_dofs = determinate_support_dofs(self.R)
            self.system = ConstrainedSystem(model.K, unit_vectors(model.K.createVecRight(), self.support_dofs),
                                            prefix="nomo_unitkgeo_")
        else:
            self.system = model.constrained_system(prefix="nomo_unitkgeo_")
        self.kgeo = GeometricStiffness(eb, model.dirichlet)
        self.progress = progress

    def load_vector(self, case: UnitLoad, scale: float = 1.0) -> PETSc.Vec:
        """Nodal load (N) of ``scale`` × the unit case, Dirichlet DOFs zeroed (not relieved)."""
        if case.kind == "interface":
            load6 = np.zeros(6)
            load6[case.component] = scale
            f = self.model.interfaces[case.interface].load_vector(load6)
        else:
            f = self._body_load.assemble(-scale * np.asarray(case.a0), -scale * np.asarray(case.A))
        self.model.zero_dirichlet(f)
        return f

    def relieved(self, f: PETSc.Vec) -> PETSc.Vec:
        """f − MR (RᵀMR)⁻¹ Rᵀ f: the load balanced by rigid-body inertia (free body only)."""
        if not self.free:
            raise InputError("inertia relief applies to a free body only (this solver is for a supported one)")
        c = np.linalg.solve(self.RtMR, np.array([r.dot(f) for r in self.R]))
        g = f.copy()
        for ci, mr in zip(c, self.MR):
            g.axpy(-ci, mr)
        return g

    def resultant(self, f: PETSc.Vec) -> np.ndarray:
        """Rᵀf: resultant force (N) and moment about the origin (N·m) of a nodal load."""
        R = self.R if self.free else _rigid_modes(self.model.eb)
        return np.array([r.dot(f) for r in R])

    def displacement(self, f: PETSc.Vec) -> PETSc.Vec:
        """Linear static displacement (m) of load f: supported solve, or inertia relief with Rᵀ M u = 0."""
        if not self.free:
            u, _ = self.system.solve(f)
            return u
        g = self.relieved(f)
        u, lam = self.system.solve(g)
        # A balanced load needs no reactions at the 3-2-1 support: |λ| is round-off of ‖f‖₁.
        worst = float(np.abs(lam).max(initial=0.0)) / max(f.norm(PETSc.NormType.NORM_1), 1e-300)
        if not worst < RELIEF_REACTION_TOL:
            raise NumericalError(f"inertia relief: the relieved load is not balanced: max reaction / ||f||_1 = "
                                 f"{worst:.1e} (tol {RELIEF_REACTION_TOL:.0e}); are the rigid modes those of this M?")
        mu = self.model.M.createVecLeft()
        self.model.M.mult(u, mu)
        c = np.linalg.solve(self.RtMR, np.array([r.dot(mu) for r in self.R]))
        for ci, r in zip(c, self.R):
            u.axpy(-ci, r)
        mu.destroy()
        return u

    def geometric_stiffness(self, f: PETSc.Vec) -> PETSc.Mat:
        """K_geo(σ(u)) of the stress state of load f (N/m).

        A free body's load that inertia relief cancels (a rigid-body acceleration: the load is M r for a
        rigid field r, by the rule of reference.quadrature's body_load kind) has no stress: K_geo = 0,
        returned with K's pattern, without the solve and the assembly.
        """
        if self.free:
            g = self.relieved(f)
            rest = g.norm(PETSc.NormType.NORM_1)
            g.destroy()
            if rest <= RIGID_LOAD_TOL * f.norm(PETSc.NormType.NORM_1):
                Z = self.model.K.duplicate(copy=False)
                Z.setOption(PETSc.Mat.Option.SYMMETRIC, True)
                return Z
        u = self.displacement(f)
        try:
            return self.kgeo.assemble(u)
        finally:
            u.destroy()

    def destroy(self):
        """Free the factorised system."""
        self.system.destroy()


def _rigid_modes(eb) -> list[PETSc.Vec]:
    """Translations e_i and rotations e_i × x about the origin at the owned nodes."""
    X = eb.owned_node_coordinates()
    vecs = []
    for k in range(6):
        w = np.zeros_like(X)
        if k < 3:
            w[:, k] = 1.0
        else:
            w[:] = np.cross(np.eye(3)[k - 3], X)
        v = dfx.new_petsc_vec(eb.V)
        v.setArray(w.reshape(-1))
        vecs.append(v)
    return vecs


def unit_geometric_stiffness(model: ReferenceModel, cases=None, free: bool | None = None,
                             progress=None) -> dict[str, PETSc.Mat]:
    """{case name: K̂_geo (PETSc Mat, N/m per unit load)} for the unit load cases.

    cases: UnitLoad objects or names (default: every interface's six cases,
    then the twelve inertia cases). free: inertia relief (default: the body
    has no supports). Ordered as given.
    """
    if cases is None:
        cases = interface_loads(model) + inertia_loads()
    cases = [unit_load(model, c) if isinstance(c, str) else c for c in cases]
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise InputError(f"unit geometric stiffness: cases {names} name one case twice")
    solver = UnitLoadSolver(model, free=free)
    out = {}
    meter = Meter(len(cases), "cases")
    try:
        for i, case in enumerate(cases):
            if progress:
                progress(MeterLine(f"{meter.line(i, 'unit geometric stiffness')}; case {case.name} "
                                   f"({i + 1}/{len(cases)})"))
            f = solver.load_vector(case)
            out[case.name] = solver.geometric_stiffness(f)
            f.destroy()
    finally:
        solver.destroy()
    return out


def combine(mats: dict[str, PETSc.Mat], loads: dict[str, float]) -> PETSc.Mat:
    """Σ_j L_j K̂_j for loads {case name: L_j} (what a simulation assembles)."""
    unknown = [k for k in loads if k not in mats]
    if unknown or not loads:
        raise InputError(f"combine: load cases {unknown or '(none)'} not among the unit matrices ({', '.join(mats)})")
    names = list(loads)
    out = mats[names[0]].duplicate(copy=True)
    out.scale(float(loads[names[0]]))
    for n in names[1:]:
        out.axpy(float(loads[n]), mats[n], structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
    return out


# ---------------------------------------------------------------- storage
def _gather_csr(A: PETSc.Mat, comm):
    indptr, indices, data = A.getValuesCSR()
    parts = comm.gather((np.asarray(indptr), np.asarray(indices), np.asarray(data)), root=0)
    if comm.rank != 0:
        return None
    ptrs, idx, vals, offset = [np.zeros(1, dtype=np.int64)], [], [], 0
    for p, i, d in parts:
        ptrs.append(p[1:].astype(np.int64) + offset)
        offset += int(p[-1])
        idx.append(i.astype(np.int64))
        vals.append(d)
    return np.concatenate(ptrs), np.concatenate(idx), np.concatenate(vals)


def _gather_coordinates(model: ReferenceModel):
    X = model.eb.owned_node_coordinates()
    parts = model.comm.gather(np.asarray(X, dtype=float), root=0)
    return np.concatenate(parts, axis=0) if model.comm.rank == 0 else None


def save_unit_geometric_stiffness(path: str, model: ReferenceModel, mats: dict[str, PETSc.Mat],
                                  cases=None, free: bool | None = None) -> None:
    """Write the matrices (layout in the module docstring). Collective; rank 0 writes."""
    comm = model.comm
    cases = {c.name: c for c in (cases or [])}
    for name in mats:
        if name not in cases:
            cases[name] = unit_load(model, name)
    free = (not model.case.supports) if free is None else free
    coords = _gather_coordinates(model)
    gathered = {name: _gather_csr(A, comm) for name, A in mats.items()}

    def write():
        import h5py

        try:
            with atomic_file(path, prefix=".nomo-kgeo-", suffix=".h5") as tmp, h5py.File(tmp, "w") as f:
                f.attrs["schema"] = SCHEMA
                f.attrs["n_dofs"] = model.n_dofs
                f.attrs["support"] = "inertia_relief" if free else "supported"
                f.attrs["dof_ordering"] = ("DOF 3*i + c = component c (x, y, z) of node i of /dof_coordinates; "
                                           f"PETSc global numbering of a run on {comm.size} rank(s)")
                f.attrs["units"] = "K_geo in N/m per unit load (see each case's unit); coordinates in m"
                f.attrs["ranks"] = comm.size
                f.attrs["case"] = json.dumps(model.case.raw, default=str)
                f.create_dataset("dof_coordinates", data=coords)
                g = f.create_group("cases")
                for name, (indptr, indices, data) in gathered.items():
                    c = cases[name]
                    gi = g.create_group(name)
                    gi.create_dataset("indptr", data=indptr)
                    gi.create_dataset("indices", data=indices)
                    gi.create_dataset("data", data=data)
                    gi.attrs["kind"] = c.kind
                    gi.attrs["interface"] = c.interface or ""
                    gi.attrs["component"] = -1 if c.component is None else c.component
                    gi.attrs["a0"] = np.asarray(c.a0, dtype=float)
                    gi.attrs["A"] = np.asarray(c.A, dtype=float)
                    gi.attrs["unit"] = c.unit
        except OSError as exc:
            raise InputError(f"cannot write unit geometric stiffness file '{path}': {exc}") from exc

    run_on_root(comm, write, what=f"writing {path}")


@dataclass
class UnitGeometricStiffnessFile:
    """What :func:`load_unit_geometric_stiffness` returns: scipy CSR matrices in the file's numbering."""

    matrices: dict            # name -> scipy.sparse.csr_matrix (n_dofs × n_dofs)
    cases: dict               # name -> UnitLoad
    dof_coordinates: np.ndarray
    attrs: dict


def load_unit_geometric_stiffness(path: str) -> UnitGeometricStiffnessFile:
    """Read a file written by :func:`save_unit_geometric_stiffness` (serial, any rank)."""
    import h5py
    import scipy.sparse as sp

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise InputError(f"unit geometric stiffness file '{path}' cannot be read: {exc}") from None
    with f:
        if f.attrs.get("schema") != SCHEMA:
            raise InputError(f"{path}: schema {f.attrs.get('schema')!r}, expected {SCHEMA} "
                             "(write it with save_unit_geometric_stiffness)")
        n = int(f.attrs["n_dofs"])
        mats, cases = {}, {}
        for name, g in f["cases"].items():
            mats[name] = sp.csr_matrix((g["data"][()], g["indices"][()], g["indptr"][()]), shape=(n, n))
            comp = int(g.attrs["component"])
            cases[name] = UnitLoad(name, str(g.attrs["kind"]), str(g.attrs["interface"]) or None,
                                   None if comp < 0 else comp, tuple(float(v) for v in g.attrs["a0"]),
                                   _t(g.attrs["A"]), str(g.attrs["unit"]))
        return UnitGeometricStiffnessFile(mats, cases, f["dof_coordinates"][()],
                                          {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()})


def to_petsc(csr, like: PETSc.Mat) -> PETSc.Mat:
    """A PETSc Mat with the row distribution of ``like`` from a global CSR in the same numbering."""
    (r0, r1), N = like.getOwnershipRange(), like.getSize()[0]
    if csr.shape != (N, N):
        raise InputError(f"unit geometric stiffness of size {csr.shape} does not fit a matrix of size {N}")
    block = csr[r0:r1]
    A = PETSc.Mat().createAIJ(like.getSizes(), comm=like.getComm())
    A.setPreallocationCSR((block.indptr.astype(PETSc.IntType), block.indices.astype(PETSc.IntType), block.data))
    A.assemble()
    return A


def dof_permutation(file_coordinates: np.ndarray, model: ReferenceModel, tol: float = 1e-9) -> np.ndarray:
    """For this rank's owned nodes, their node indices in a file's /dof_coordinates (matched within tol, m)."""
    from scipy.spatial import cKDTree

    X = model.eb.owned_node_coordinates()
    dist, idx = cKDTree(file_coordinates).query(X)
    bad = model.comm.allreduce(int(np.sum(dist > tol)), op=MPI.SUM)
    if bad:
        raise InputError(f"unit geometric stiffness file: {bad} node(s) of this mesh have no node in the file "
                         f"within {tol} m (another mesh?)")
    return idx
