"""Reduce one body file to modal data: the pipeline behind `nomo reduce`.

    body file ─► mesh, materials, interfaces, supports (reference.model.build_model; checked before assembly)
              ─► K, M of the unconstrained body (and with the Dirichlet supports of a supported frame)
              ─► modes: eigenmodes (Buckens, clamped or supported frame) + frequency-response modes at ω₀
                 ─► orthogonalise (M-orthonormal, K-diagonal, dependent vectors dropped)
                 ─► deselect frm with ω̄ > omega_max_hz;     or the model-F recipe
              ─► invariants, interface motions Bᵀφ, damping, optional shapes / stress modes / unit K_geo
              ─► ModalData (gathered on rank 0; global node-major DOF numbering)

Collective on ``comm``; every rank returns the summary, rank 0 also the data.
"""
from __future__ import annotations

import dataclasses
import datetime
import json
import os
import time
from dataclasses import dataclass, field

import numpy as np

from core.errors import InputError, NumericalError
from reduction.body_file import BodyFile
from reduction.damping import reduced_damping
from reduction.invariants import floating_frame_invariants, frame_coupling
from reduction.modal_data import SCHEMA, ModalData
from reduction.modeset import Dropped, ModeSet

DOF_ORDERING = ("node-major: DOF 3*i + k is component k (0 x, 1 y, 2 z) of node i; node i at "
                "/mesh/node_coordinates[i]; global PETSc numbering of the run that wrote the file")
UNITS = {"length": "m", "mass": "kg", "time": "s", "force": "N", "frequency": "Hz", "stress": "Pa",
         "modal_coordinate": "kg^0.5*m (mass-normalised modes: phi^T M phi = 1)"}


@dataclass
class Reduction:
    """The outcome of reduce_body: a JSON-ready summary, the modal data (rank 0 only), timings (s).

    model and modes: the reference model (K, M, interfaces) and the final mode set, for checks.
    """

    summary: dict
    data: ModalData | None = None        # rank 0 only
    timings: dict = field(default_factory=dict)
    model: object = field(default=None, repr=False)   # the ReferenceModel (K, M, interfaces), for checks
    modes: ModeSet | None = field(default=None, repr=False)


def _case_for(bf: BodyFile):
    """The reference Case of the body: no loads; the clamped frame's interface as a six-component support,
    the body file's [[supports]] for the supported frame, none for the Buckens frame."""
    from reference.components import Support

    supports = {"clamped": (Support(bf.frame_interface),) if bf.frame == "clamped" else (),
                "supported": bf.case.supports, "buckens": ()}[bf.frame]
    return dataclasses.replace(bf.case, supports=supports)


def _unsupported_matrices(model):
    """(K, M) of the body without Dirichlet rows: the model's own, or assembled again when it has them.

    The invariants integrate rigid-body fields against M (∫ρ φ dV is Φ_tᵀ M Φ), which rows zeroed at the
    supported DOFs would cut short; the modes vanish there, so ΦᵀKΦ and ΦᵀMΦ are the same either way.
    """
    if not model.dirichlet:
        return model.K, model.M
    from reference.elasticity import assemble_mass, assemble_stiffness

    return assemble_stiffness(model.eb), assemble_mass(model.eb)


def reduce_body(bf: BodyFile, comm, *, progress=None, command_line: str = "") -> Reduction:
    """Run the reduction of ``bf`` on ``comm`` (collective); see the module docstring."""
    from reference.dolfinx_compat import jit_time
    from reference.model import build_model

    say = progress or (lambda msg: None)
    timings: dict[str, float] = {}
    jit0 = jit_time()
    t = time.perf_counter()
    say(f"{bf.source}: mesh and interfaces on {comm.size} rank(s)")
    model = build_model(_case_for(bf), comm, allow_free=True)
    eb = model.eb
    timings["setup"] = time.perf_counter() - t
    if bf.recipe.eigen:                 # before assembly and the solve: a count the DOFs or memory cannot take
        from core.input_checks import mode_count

        mode_count(f"{bf.source}: [modes] eigen", bf.recipe.eigen + (0 if bf.frame != "buckens" else 6), eb.n_dofs,
                   "lower [modes] eigen (--set modes.eigen=N)")

    t = time.perf_counter()
    K, M = model.K, model.M
    K0, M0 = _unsupported_matrices(model)
    timings["assembly"] = time.perf_counter() - t
    say(f"assembled K and M: {eb.n_dofs} DOFs, degree {bf.case.degree}"
        + (f", {len(bf.case.supports)} support(s)" if bf.frame == "supported" else ""))

    try:
        modes, dropped, steps = _mode_set(bf, model, K, M, say, timings, M0=M0)
    except NumericalError as exc:
        if eb.thin is None or not eb.thin.findings:
            raise
        # The a-priori mesh check (reference.thin_body) found why: say so with the solver's measurement.
        raise NumericalError(f"{exc} — likely cause: {eb.thin.hint}") from None

    t = time.perf_counter()
    say(f"invariants of {len(modes)} modes")
    inv = floating_frame_invariants(eb, modes, M0, K0)
    damping = reduced_damping(inv.modal_mass, inv.modal_stiffness, bf.damping.type, alpha=bf.damping.alpha,
                              beta=bf.damping.beta, ratio=bf.damping.ratio)
    timings["invariants"] = time.perf_counter() - t
    datasets, attrs = _assemble(bf, model, modes, inv, damping, dropped, comm, say, command_line, timings)

    ct, cr = frame_coupling(inv)
    jit_s, jit_forms = (a - b for a, b in zip(jit_time(), jit0))
    say("phases: " + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items())
        + f"; of them form compilation (JIT) {jit_s:.1f} s for {jit_forms} forms (compiled on a first run, "
        "loaded from the cache after)")
    summary = {
        "body_file": bf.source,
        "title": bf.title,
        "frame": bf.frame,
        "frame_interface": bf.frame_interface,
        "supports": support_labels(bf),
        "n_modes": len(modes),
        "frequencies_hz": [{"index": i, "kind": k, "frequency_hz": float(f), "generator": g}
                           for i, (k, f, g) in enumerate(zip(modes.kinds, modes.frequencies_hz, modes.generators))],
        "dropped": [dataclasses.asdict(d) for d in dropped],
        "recipe_steps": steps,
        "n_dofs": eb.n_dofs,
        "n_nodes": eb.n_dofs // 3,
        "ranks": comm.size,
        "mass_kg": inv.mass,
        "centre_of_mass_m": inv.centre_of_mass.tolist(),
        "frame_coupling": {"translational": ct, "rotational": cr},
        "interfaces": {n: {"carries": bf.carries[n]} for n in bf.carries},
        "datasets": {},
        # seconds spent creating compiled forms (within timings_s' phases): FFCx and the C compiler on a
        # first run, loading the cached modules after
        "jit": {"seconds": float(jit_s), "forms": int(jit_forms)},
    }
    data = None
    if comm.rank == 0:
        attrs["/provenance"]["timings_json"] = json.dumps(timings)
        data = ModalData(datasets, attrs, source="")
        summary["datasets"] = {p: list(np.shape(a)) for p, a in sorted(datasets.items())}
    summary["datasets"] = comm.bcast(summary["datasets"], root=0)
    return Reduction(summary, data, timings, model, modes)


def support_labels(bf: BodyFile) -> list[str]:
    """The supports of a supported frame as "curve edges: uy" (one per [[supports]]); [] for the other frames."""
    if bf.frame != "supported":
        return []
    return [f"{s.on} {s.interface}: {','.join(s.components)}" + (" (patch)" if s.on == "interface"
                                                                 and s.kind == "dirichlet" else "")
            for s in bf.case.supports]


# ---------------------------------------------------------------- modes
def _mode_set(bf: BodyFile, model, K, M, say, timings, M0=None) -> tuple[ModeSet, list[Dropped], list[str]]:
    """The final mode set of ``bf`` on K, M (with the supports' Dirichlet rows); M0: M without them."""
    from reduction.deselection import deselect_by_frequency
    from reduction.eigenmodes import eigenmodes, rigid_body_modes
    from reduction.frm import frequency_response_modes
    from reduction.orthogonalise import orthogonalise
    from reduction.unit_loads import unit_loads
    from reference.components import LOAD_COMPONENTS

    r = bf.recipe
    eb = model.eb
    coords = eb.owned_node_coordinates()
    M0 = M if M0 is None else M0
    clamped = bf.frame == "clamped"
    free = bf.frame == "buckens"
    # held bodies: the clamped frame's six Bᵀφ = 0 rows, or the supports' interface rows (their Dirichlet
    # supports are in K and M)
    constraints = list(model.interfaces[bf.frame_interface].columns) if clamped else list(model.constraint_vecs)
    if r.frm:
        comps = {n: LOAD_COMPONENTS[:3] if bf.carries[n] == "forces" else LOAD_COMPONENTS for n in r.frm}
        loads = unit_loads({n: model.interfaces[n] for n in r.frm}, comps)
        for _, vec in loads:
            # a load on supported DOFs goes into the supports: its static mode there is zero (and a unit
            # load on a held patch a zero vector, which orthogonalise drops as dependent)
            model.zero_dirichlet(vec)
    if r.recipe == "F":
        return _recipe_f(bf, K, M, loads, coords, constraints, say, timings)

    t = time.perf_counter()
    # Buckens frame: the rigid modes join the set so that orthogonalise takes them out of the frm.
    if r.eigen:
        if bf.frame == "supported":
            modes = eigenmodes(K, M, r.eigen, free=False, constraints=constraints, progress=say)
        else:
            modes = eigenmodes(K, M, r.eigen, free=True, coords=coords, frame=bf.frame, constraints=constraints,
                               rigid=free, progress=say)
    else:
        modes = rigid_body_modes(M, coords, K=K) if free else None
    timings["eigen"] = time.perf_counter() - t
    selected: list[Dropped] = []
    # ω₁ of the body (the paper's ω₀ = ω₁/2), taken before a selection that may drop the first eigenmode
    first_hz = float(modes.of_kind("eigen").frequencies_hz[0]) if r.eigen else None
    if r.select is not None:
        t = time.perf_counter()
        modes, selected = _select_by_participation(bf, model, M0, modes, say, K=K, free=free, constraints=constraints,
                                                    coords=coords)
        timings["selection"] = time.perf_counter() - t
    md = None
    if r.modal_derivatives:
        t = time.perf_counter()
        md = _modal_derivative_modes(model, K, M, modes.of_kind("eigen").subset(range(r.modal_derivatives)),
                                     coords, constraints, not free, say)
        timings["modal_derivatives"] = time.perf_counter() - t
    dropped: list[Dropped] = list(selected)
    t = time.perf_counter()
    if r.frm:
        first = None
        if r.omega0 == "half-first":
            first = first_hz
        known = modes.of_kind("eigen").frequencies_hz if modes is not None and "eigen" in modes.kinds else None
        frm = frequency_response_modes(K, M, loads, free=free, omega0=r.omega0, first_hz=first,
                                       coords=coords, constraints=constraints, eigen_hz=known, progress=say)
        modes = frm if modes is None else modes.concat(frm)
        timings["frm"] = time.perf_counter() - t
        t = time.perf_counter()
        # Rigid modes go first (orthogonalise works kind by kind): the frm lose their rigid-body part,
        # which puts them in the Buckens frame too; the rigid modes are then dropped (the frame carries them).
        modes, dropped = orthogonalise(modes, K, M, progress=say)
        timings["orthogonalise"] = time.perf_counter() - t
        if r.omega_max_hz is not None:
            modes, out = deselect_by_frequency(modes, r.omega_max_hz)
            dropped += out
    else:
        timings["frm"] = 0.0
    if md is not None:
        # After deselection: modal derivatives are stiff by nature (membrane, axial shapes), their ω̄ says
        # nothing about their part in the quadratic response. Joined to the set by reduction.augment.
        from reduction.augment import augment

        t = time.perf_counter()
        modes, out = augment(modes, md, K, M, progress=say)
        dropped += out
        timings["augment"] = time.perf_counter() - t
    modes = modes.subset([i for i, k in enumerate(modes.kinds) if k != "rigid"])
    if not len(modes):
        raise InputError(f"{bf.source}: no modes left after deselection (dropped: "
                         f"{'; '.join(d.generator + ': ' + d.reason for d in dropped)}); raise omega_max_hz")
    steps = [f"eigenmodes: {sum(k == 'eigen' for k in modes.kinds)} ({bf.frame} frame)"]
    if r.select is not None:
        s = r.select
        rule = f"the {s.count} largest" if s.count is not None else f"factors >= {s.threshold:g}"
        steps.append(f"participation selection (model E): {rule} of {r.eigen} eigenmodes for "
                     + (f"{len(s.load_sets)} interface load set(s)" if s.load_sets else f"{len(s.cases)} load case(s)")
                     + f" at {', '.join(s.points)}; {len(selected)} dropped")
    if r.frm:
        steps.append(f"frm: {len(loads)} unit loads at omega0 = {r.omega0}"
                     + (f" (f1 = {first:.5g} Hz)" if r.omega0 == "half-first" else " Hz"))
        steps.append(f"orthogonalise and deselect: {sum(k == 'frm' for k in modes.kinds)} frm kept, "
                     f"{len(dropped)} dropped")
    if md is not None:
        steps.append(f"modal derivatives: {len(md)} of the first {r.modal_derivatives} eigenmodes, "
                     f"{sum(k == 'modal_derivative' for k in modes.kinds)} kept (reduction.augment)")
    return modes, dropped, steps


def _select_by_participation(bf: BodyFile, model, M, modes: ModeSet, say, *, K=None, free=False, constraints=(),
                             coords=None) -> tuple[ModeSet, list[Dropped]]:
    """Model E: the eigenmodes kept by their participation factors for the body file's load states.

    From cases: each case's supports and loads are applied to this body (reference.model.with_case);
    its static deformation u_s is one load state. From interface loads (``select.loads``): each load
    set's nodal load f = Σ L_c b_c deforms the body in its own frame (K: with the frame's supports,
    ``constraints``: the clamped interface or the supports' rows; ``free``: inertia relief). The
    factors are those of reduction.selection at the named interfaces' motions. Rigid modes (Buckens
    frame) are always kept.
    """
    from reduction.selection import (
        frame_deformations,
        interface_load_vector,
        interface_points,
        participation_factors,
        select_by_participation,
        static_deformations,
    )
    from reference.case import load_case
    from reference.model import with_case

    s = bf.recipe.select
    states = []
    if s.load_sets:
        vecs = []
        for ls in s.load_sets:
            f = interface_load_vector(model.interfaces, ls.loads)
            model.zero_dirichlet(f)          # a load on supported DOFs goes into the supports
            vecs.append(f)
        if say:
            say(f"participation: deformation under {len(vecs)} interface load set(s) "
                f"({'inertia relief' if free else bf.frame + ' frame'})")
        rigid = modes.of_kind("rigid") if free and "rigid" in modes.kinds else None
        states = frame_deformations(K, M, vecs, free=free, rigid=rigid, coords=coords, constraints=constraints)
        source = {"loads": [ls.name for ls in s.load_sets]}
        if s.loads_file:
            source["loads_file"] = os.path.basename(s.loads_file)
    else:
        for path in s.cases:
            case = with_case(model, load_case(path))
            if say:
                say(f"participation: static deformation under {os.path.basename(path)} "
                    f"({len(case.case.loads)} load(s), {len(case.case.supports)} support(s))")
            states += static_deformations(case.K, [case.load_vector()], constraints=case.constraint_vecs)
        source = {"cases": [os.path.basename(p) for p in s.cases]}
    factors = participation_factors(modes, M, states, interface_points(*[model.interfaces[p] for p in s.points]))
    kept, dropped = select_by_participation(modes, factors, threshold=s.threshold, count=s.count)
    prov = dict(kept.provenance)
    prov["selection"] = {"by": "participation", "count": s.count, "threshold": s.threshold,
                         **source, "points": list(s.points),
                         "factors": {g: (None if not np.isfinite(f) else float(f))
                                     for g, f in zip(modes.generators, factors)},
                         "kept": [g for g in kept.generators if not g.startswith("rigid")]}
    if say:
        say(f"participation: kept {', '.join(prov['selection']['kept'])}")
    return ModeSet(kept.vectors, kept.kinds, kept.frequencies_hz, kept.generators, kept.normalisation, prov), dropped


def _modal_derivative_modes(model, K, M, basis, coords, constraints, held, say) -> ModeSet:
    """θ_ij of the basis eigenmodes (reduction.modal_derivatives): inertia relief (Buckens), or held by the
    frame's Cᵀθ = 0 and the supports (their Dirichlet DOFs: the force there goes into the supports)."""
    from reduction.modal_derivatives import modal_derivatives
    from reference.svk_expansion import QuadraticForce

    qf = QuadraticForce(model.eb)

    def force(a, b):
        p = qf(a, b)
        model.zero_dirichlet(p)
        return p

    return modal_derivatives(K, M, basis, force, free=not held, coords=coords,
                             constraints=constraints if held else (), progress=say)


def _recipe_f(bf, K, M, loads, coords, constraints, say, timings):
    """The paper's model F (reduction.recipe_f): eigen, frm, orthogonalise and deselection in one call.

    A clamped frame is the recipe's supported body with the frame interface's six Bᵀφ = 0 rows
    (the same modes as eigenmodes(frame="clamped")), a supported frame the body held by its supports;
    the Buckens frame its free body, rigid modes orthogonalised against first and then left out.
    """
    from reduction.recipe_f import recipe_f

    r = bf.recipe
    t = time.perf_counter()
    factor = None if r.omega_max_hz is None else r.omega_max_hz / r.omega_a_hz
    kwargs = {} if factor is None else {"omega_max_factor": factor}
    if r.min_contribution is not None:
        kwargs["min_contribution"] = r.min_contribution
    res = recipe_f(K, M, loads, r.omega_a_hz, free=bf.frame == "buckens", coords=coords, constraints=constraints,
                   omega0=r.omega0, rigid=False, progress=say, **kwargs)
    timings["recipe_f"] = time.perf_counter() - t
    modes = res.modes
    if not len(modes):
        raise InputError(f"{bf.source}: recipe F kept no modes; raise omega_a_hz")
    return modes, list(res.dropped), [st.line() for st in res.steps]


# ---------------------------------------------------------------- file contents
def _gather_rows(comm, local: np.ndarray):
    parts = comm.gather(np.ascontiguousarray(local), root=0)
    return np.concatenate(parts, axis=0) if comm.rank == 0 else None


def _json(obj) -> str:
    def default(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        if dataclasses.is_dataclass(o):
            return dataclasses.asdict(o)
        return str(o)

    return json.dumps(obj, default=default, sort_keys=True)


def _assemble(bf: BodyFile, model, modes: ModeSet, inv, damping, dropped, comm, say, command_line="", timings=None):
    """(datasets, attrs) of the modal data file; complete on rank 0 (other ranks: partial, unused)."""
    from reference import dolfinx_compat as dfx
    from reference.cell_nodes import cell_corner_nodes
    from reference.patch_nodes import patch_nodes

    eb = model.eb
    m = len(modes)
    timings = {} if timings is None else timings
    t = time.perf_counter()
    X = _gather_rows(comm, eb.owned_node_coordinates())
    ds: dict[str, np.ndarray] = {}
    at: dict[str, dict] = {}
    ds["/mesh/node_coordinates"] = X
    cells = _gather_rows(comm, cell_corner_nodes(eb))
    if comm.rank == 0:
        ds["/mesh/cells"] = cells            # corners of every cell, VTK order: the field output's topology
    ds["/modes/kinds"] = np.array(modes.kinds, dtype=str)
    ds["/modes/generators"] = np.array(modes.generators, dtype=str)
    ds["/modes/frequencies_hz"] = np.asarray(modes.frequencies_hz, dtype=float)
    ds["/reduced/mass"] = inv.modal_mass
    ds["/reduced/stiffness"] = inv.modal_stiffness
    ds["/reduced/damping"] = damping
    at["/reduced/damping"] = {"model": bf.damping.type, "alpha": bf.damping.alpha, "beta": bf.damping.beta,
                              "ratio": bf.damping.ratio}
    for name, arr in inv.arrays().items():
        ds[f"/invariants/{name}"] = np.asarray(arr, dtype=float)
    if bf.mode_shapes:
        shapes = _gather_rows(comm, modes.local_array())
        ds["/modes/shapes"] = shapes
    for name, iface in model.interfaces.items():
        motion = np.array([iface.motion(v) for v in modes.vectors]).T.reshape(6, m)
        nodes, weights = patch_nodes(eb, iface.surface)
        nodes_all, w_all = _gather_rows(comm, nodes), _gather_rows(comm, weights)
        ds[f"/interfaces/{name}/motion"] = motion
        ds[f"/interfaces/{name}/nodes"] = nodes_all
        ds[f"/interfaces/{name}/weights"] = w_all
        at[f"/interfaces/{name}"] = {"surface": iface.surface, "carries": bf.carries[name],
                                     "point": np.asarray(iface.point, dtype=float),
                                     "centroid": np.asarray(iface.centroid, dtype=float), "area": float(iface.area),
                                     "components": "ux,uy,uz,rx,ry,rz (m and rad per unit modal coordinate, "
                                                   "at the reference point)"}
    timings["interfaces"] = time.perf_counter() - t
    if bf.stress_modes:
        from reference.stress_modes import VOIGT, CellStress

        t = time.perf_counter()
        say(f"stress modes: σ(φ) cell means of {m} modes")
        cs = CellStress(eb)
        local = np.stack([cs(v) for v in modes.vectors]) if m else np.zeros((0, cs.n_owned, 6))
        parts = comm.gather(local, root=0)
        centres = _gather_rows(comm, cs.centres)
        if comm.rank == 0:
            ds["/stress_modes/values"] = np.concatenate(parts, axis=1)
            ds["/stress_modes/cell_centres"] = centres
        at["/stress_modes"] = {"location": "cell_mean", "voigt": ",".join(VOIGT), "unit": "Pa per unit modal coordinate"}
        timings["stress_modes"] = time.perf_counter() - t
    if bf.geometric_stiffness:
        t = time.perf_counter()
        _geometric_stiffness(bf, model, modes, ds, at, say)
        timings["geometric_stiffness"] = time.perf_counter() - t
    if bf.second_order:
        t = time.perf_counter()
        _second_order(model, modes, inv, ds, at, comm, say)
        timings["second_order"] = time.perf_counter() - t
    from meshes.registry import mesh_hash

    mh, hashed = mesh_hash(bf.case.mesh)          # the key the scene plan gives the mesh (scenes/plan.py)
    cell_type = dfx.cell_name(eb.mesh)
    at["/"] = {"schema": SCHEMA, "title": bf.title, "body_file": os.path.abspath(bf.source), "frame": bf.frame,
               "frame_interface": bf.frame_interface or "", "supports": "; ".join(support_labels(bf)),
               "normalisation": modes.normalisation,
               "dof_ordering": DOF_ORDERING, "n_nodes": int(eb.n_dofs // 3), "n_dofs": int(eb.n_dofs),
               "n_modes": int(m), "element_degree": int(bf.case.degree), "cell_type": cell_type,
               "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    at["/units"] = dict(UNITS)
    at["/modes"] = {"normalisation": modes.normalisation,
                    "recipe": "F" if bf.recipe.recipe == "F" else "explicit",
                    "recipe_json": _json(dataclasses.asdict(bf.recipe))}
    at["/provenance"] = {"mesh_hash": mh, "mesh_hashed": hashed, "body_file_text": bf.text,
                         "command_line": command_line or f"nomo reduce {bf.source}", "versions_json": _json(dfx.versions()),
                         "modes_json": _json(modes.provenance), "dropped_json": _json([dataclasses.asdict(d) for d in dropped]),
                         "consistency_json": _json(inv.consistency), "ranks": int(comm.size),
                         "frame_coupling": np.array(frame_coupling(inv))}
    return ds, at


def _second_order(model, modes, inv, ds, at, comm, say):
    """Model C: /second_order/k2 and k3 of the final modes (reduction.reduced_svk), same on every rank."""
    from reduction.reduced_svk import reduced_svk
    from reference.quadrature_gradients import QuadratureGradients

    red = reduced_svk(QuadratureGradients(model.eb), modes.vectors, comm, progress=say)
    k = np.asarray(inv.modal_stiffness, dtype=float)
    # K1 of the SVK quadrature against /reduced/stiffness (the linear form's own rule): equal on
    # straight-sided cells, the quadrature error of the linear part otherwise.
    k1_difference = float(np.abs(red.k1 - k).max() / max(np.abs(k).max(), 1e-300))
    ds["/second_order/k2"] = red.k2
    ds["/second_order/k3"] = red.k3
    at["/second_order"] = {
        "meaning": "f_int(q) = K q + sum_ij k2[a,i,j] q_i q_j + sum_ijk k3[a,i,j,k] q_i q_j q_k (St. Venant-Kirchhoff, "
                   "K = /reduced/stiffness); k2, k3 fully symmetric",
        "unit": "those of /reduced/stiffness per unit q (k2) and per unit q^2 (k3): mass-normalised modes "
                "1/(s^2 kg^0.5 m) and 1/(s^2 kg m^2)",
        "quadrature_degree": int(red.provenance["quadrature_degree"]),
        "k1_relative_difference": k1_difference}


def _geometric_stiffness(bf, model, modes, ds, at, say):
    try:
        from reference.unit_geometric_stiffness import inertia_loads, interface_loads, unit_geometric_stiffness
    except ImportError as exc:
        raise InputError(f"{bf.source}: options.geometric_stiffness = true needs "
                         f"reference/unit_geometric_stiffness.py, which this nomo lacks ({exc}); set it false") from None
    cases = []
    for name in bf.carries:
        if bf.frame == "clamped" and name == bf.frame_interface:
            continue  # the frame interface's loads are the support reactions
        k = 3 if bf.carries[name] == "forces" else 6
        cases.extend(interface_loads(model, [name])[:k])
    cases.extend(inertia_loads())
    say(f"unit geometric stiffness: {len(cases)} load cases")
    mats = unit_geometric_stiffness(model, cases, free=bf.frame == "buckens", progress=say)
    for case in cases:
        A = mats[case.name]
        ds[f"/geometric_stiffness/{case.name}"] = modes.project(A)
        at[f"/geometric_stiffness/{case.name}"] = {
            "kind": case.kind, "unit": case.unit, "interface": case.interface or "",
            "component": -1 if case.component is None else int(case.component),
            "a0": np.asarray(case.a0, dtype=float), "A": np.asarray(case.A, dtype=float).reshape(-1)}
        A.destroy()
    support = {"buckens": "inertia_relief", "clamped": "clamped frame interface",
               "supported": "the body file's supports"}[bf.frame]
    at["/geometric_stiffness"] = {"support": support,
                                  "meaning": "Phi^T Kgeo_j Phi per unit load L_j: K_geo,r(t) = sum_j L_j(t) * dataset_j"}
