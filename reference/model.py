"""A case made concrete: the body mesh in DOLFINx, materials, interfaces,
supports and load vectors — what every nodal analysis starts from.

Every check that can fail on bad input happens here before any matrix is
assembled: surfaces exist, volumes have materials, reference points are
finite, the supports hold the body.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from petsc4py import PETSc

from core.errors import InputError
from reference import dolfinx_compat as dfx
from reference.algebra.constrained import ConstrainedSystem
from reference.body_mesh import BodyMesh, from_gmsh_model, read_msh
from reference.case import Case
from reference.elasticity import ElasticBody, assemble_mass, assemble_stiffness, assign_materials, elastic_body
from reference.interfaces import Interface, interface
from reference.supports import check_no_mechanism, clamp_components, clamp_group


def load_body_mesh(case: Case, comm) -> BodyMesh:
    """The body mesh of ``case`` in DOLFINx on ``comm``: its .msh file read, or its builder run (collective)."""
    spec = case.mesh
    if spec.file:
        return read_msh(spec.file, comm)
    from meshes import registry

    opts = registry.mesh_options(spec.builder, spec, where=f"{case.source}: [mesh]")
    interfaces = registry.spec(spec.builder).interfaces
    return from_gmsh_model(comm, lambda gmsh: registry.build(spec.builder, opts, spec.params),
                           source=f"{case.source} [mesh {spec.builder}]", required_surfaces=interfaces)


@dataclass
class ReferenceModel:
    """One body of a case set up for the nodal analyses: mesh, FE space, interfaces, supports, K and M (assembled once, on first use)."""
    case: Case
    body: BodyMesh
    eb: ElasticBody
    interfaces: dict[str, Interface]
    dirichlet: list = field(default_factory=list)
    constraint_vecs: list = field(default_factory=list)
    # The result file the analysis is run for (set by `nomo reference`), so that an analysis can put
    # side files (transient fields as XDMF) next to it; None: derive names from the case file.
    output_path: str | None = None
    _K: PETSc.Mat | None = None
    _M: PETSc.Mat | None = None

    @property
    def comm(self):
        """The MPI communicator of the body's mesh."""
        return self.body.comm

    @property
    def n_dofs(self) -> int:
        """Number of displacement DOFs (global)."""
        return self.eb.n_dofs

    @property
    def K(self) -> PETSc.Mat:
        """The stiffness matrix with the Dirichlet supports (assembled on first use), N/m."""
        if self._K is None:
            self._K = assemble_stiffness(self.eb, self.dirichlet)
        return self._K

    @property
    def M(self) -> PETSc.Mat:
        """The consistent mass matrix with the Dirichlet supports (assembled on first use), kg."""
        if self._M is None:
            self._M = assemble_mass(self.eb, self.dirichlet)
        return self._M

    def constrained_system(self, K: PETSc.Mat | None = None, prefix: str = "nomo_static_") -> ConstrainedSystem:
        """A factorised ConstrainedSystem of ``K`` (default: the model's K) with the interface supports Cᵀu = 0."""
        return ConstrainedSystem(self.K if K is None else K, self.constraint_vecs, prefix=prefix)

    def load_vector(self, t: float | None = None, scale: float = 1.0) -> PETSc.Vec:
        """Σ_j time_j(t) · B_j · load_j (dead loads at the reference configuration), Dirichlet DOFs zeroed.

        t = None (static analyses): the loads as written, time functions not applied —
        a case's time functions describe the transient history only.
        """
        vec = dfx.new_petsc_vec(self.eb.V)
        for ld in self.case.loads:
            a = scale * (1.0 if t is None else ld.time(t))
            if a != 0.0:
                vec.axpy(a, self.interfaces[ld.interface].load_vector(ld.vector6))
        self.zero_dirichlet(vec)
        return vec

    def zero_dirichlet(self, vec: PETSc.Vec) -> None:
        """Set the Dirichlet-supported entries of ``vec`` to zero (in place)."""
        if self.dirichlet:
            dfx.set_bc(vec, self.dirichlet)

    def interface_motions(self, u: PETSc.Vec) -> dict[str, dict[str, list[float]]]:
        """{interface: {"u": translation (m), "rot": rotation (rad)}} of the rigid fit Bᵀu of each interface."""
        out = {}
        for name, iface in self.interfaces.items():
            m = iface.motion(u)
            out[name] = {"u": m[:3].tolist(), "rot": m[3:].tolist()}
        return out


def build_model(case: Case, comm, allow_free: bool = False) -> ReferenceModel:
    """The model of ``case`` on ``comm`` (collective).

    allow_free: accept a case without supports (a free body, e.g. for the inertia-relief unit load
    cases of reference/unit_geometric_stiffness.py); analyses other than transient need supports otherwise.
    """
    body = load_body_mesh(case, comm)
    for name, spec in case.interfaces.items():
        if spec.surface not in body.surfaces:
            raise InputError(f"{case.source}: interface '{name}' names surface '{spec.surface}', which the mesh does "
                             f"not have (surfaces: {', '.join(sorted(body.surfaces))})")
    try:
        assign_materials(body, case.materials or None)
    except InputError as exc:
        raise InputError(f"{case.source}: {exc}") from None
    eb = elastic_body(body, degree=case.degree, materials=case.materials or None)
    interfaces = {name: interface(eb, name, spec.surface, spec.point) for name, spec in case.interfaces.items()}
    if not case.supports and case.analysis != "transient" and not allow_free:
        raise InputError(f"{case.source}: no [[supports]]: a static analysis needs the body held "
                         "(e.g. [[supports]] interface = \"root\")")
    return _supported(case, body, eb, interfaces)


def with_case(model: ReferenceModel, case: Case) -> ReferenceModel:
    """The body of ``model`` (its mesh, FE space and interfaces) under ``case``'s supports and loads.

    The case's own mesh is not used: its supports and loads are applied to ``model``'s interfaces by
    name (the caller checks that the names mean the same surfaces and points). K and M are shared
    with ``model`` when neither has Dirichlet supports, else assembled on first use with the case's.
    Collective.
    """
    missing = sorted(case.acted_on - set(model.interfaces))
    if missing:
        raise InputError(f"{case.source}: names interface(s) {', '.join(missing)}, which the body does not define "
                         f"(interfaces: {', '.join(model.interfaces)})")
    out = _supported(case, model.body, model.eb, model.interfaces)
    if not out.dirichlet and not model.dirichlet:
        out._K, out._M = model._K, model._M     # no Dirichlet rows on either side: the same K and M, not assembled again
    return out


def _group_nodes(case: Case, body: BodyMesh) -> dict:
    """The node coordinates of the physical groups the case's supports name; InputError for a missing one."""
    out = {}
    for s in case.supports:
        if s.on == "interface":
            continue
        have = body.surfaces if s.on == "surface" else (body.curves if s.on == "curve" else body.points)
        if s.interface not in have or s.interface not in body.group_nodes:
            raise InputError(f"{case.source}: [[supports]] {s.on} = '{s.interface}': the mesh has no physical {s.on} "
                             f"of that name (physical {s.on}s: {', '.join(sorted(have)) or 'none'})")
        out[s.interface] = body.group_nodes[s.interface]
    return out


def _supported(case: Case, body: BodyMesh, eb: ElasticBody, interfaces: dict) -> ReferenceModel:
    """The model of ``case``'s supports (Dirichlet rows, interface constraint columns) on a built body."""
    if case.supports:
        check_no_mechanism(case.supports, {n: i.point for n, i in interfaces.items()}, source=case.source,
                           group_nodes=_group_nodes(case, body))
    dirichlet, constraint_vecs = [], []
    for s in case.supports:
        if s.on != "interface":
            try:
                dirichlet.extend(clamp_group(eb.V, body, s.on, s.interface, s.components))
            except InputError as exc:
                raise InputError(f"{case.source}: {exc}") from None
            continue
        iface = interfaces[s.interface]
        if s.kind == "dirichlet":
            dirichlet.extend(clamp_components(eb.V, body, iface.surface, s.components))
        else:
            constraint_vecs.extend(iface.columns[i] for i in s.indices)
    return ReferenceModel(case, body, eb, interfaces, dirichlet, constraint_vecs)
