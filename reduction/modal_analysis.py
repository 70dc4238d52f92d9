"""A modal analysis of one body: assemble K and M, fix patches or deflate the
rigid-body modes, solve, and report. This is what `nomo modes` runs.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from core.errors import MeshError, NumericalError
from core.input_checks import mode_count
from reduction.eigen import RIGID_FREQUENCY_HZ, EigenResult, solve_eigen
from reduction.rigid_modes import null_space_residuals, rigid_mode_vecs
from reference.body_mesh import BodyMesh
from reference.elasticity import ElasticBody, assemble_mass, assemble_stiffness, elastic_body
from reference.supports import check_no_mechanism, clamp_group, clamp_patches

# A rigid-body vector with ||K r|| / (||K|| ||r||) above this is not in K's null space.
NULL_SPACE_TOL = 1e-8


@dataclass
class ModalAnalysis:
    """The result of a modal analysis: the body, its eigenpairs, the fixed patches and timings (s).

    rigid_modes: the rigid-body modes found of a free body (None when patches are fixed).
    """

    body: ElasticBody
    result: EigenResult
    fixed: tuple[str, ...]
    rigid_modes: int | None               # free bodies: rigid-body modes found (6 for a connected solid)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Frequencies of the computed modes (Hz), ascending."""
        return self.result.frequencies_hz

    def mode_functions(self):
        """The mode shapes as displacement Functions named mode_1, mode_2, ... (for output)."""
        return [self.body.function(f"mode_{i + 1}", v) for i, v in enumerate(self.result.vectors)]


def modal_analysis(body: BodyMesh, *, n: int = 10, degree: int = 2, materials=None, fix=(), supports=(),
                   options: dict | None = None, progress=None) -> ModalAnalysis:
    """The n lowest elastic modes of ``body``; free-free when ``fix`` and ``supports`` are empty.

    fix: surfaces clamped (all displacements); supports: reference.components.Support values on
    physical surfaces, curves or points (``on``), by component — checked to hold the body first.

    Free-free: the six analytic rigid-body modes are verified to lie in K's
    null space and deflated; a further computed mode below 1 mHz means a
    mechanism (e.g. two volumes not connected) and raises MeshError.
    """
    fix, supports = tuple(fix), tuple(supports)
    if supports and not fix:
        check_no_mechanism(supports, {}, source=body.source or "mesh", group_nodes=body.group_nodes)
    t0 = time.perf_counter()
    eb = elastic_body(body, degree=degree, materials=materials)
    mode_count("--n", n + (0 if fix else 6), eb.n_dofs, "lower --n")   # before assembly; rigid modes too
    bcs = clamp_patches(eb.V, body, fix) if fix else []
    for sup in supports:
        bcs.extend(clamp_group(eb.V, body, sup.on, sup.interface, sup.components))
    held = fix + tuple(f"{sup.interface}:{','.join(sup.components)}" for sup in supports)
    timings = {"setup": time.perf_counter() - t0}
    t1 = time.perf_counter()
    K = assemble_stiffness(eb, bcs)
    M = assemble_mass(eb, bcs)
    timings["assembly"] = time.perf_counter() - t1
    deflation = []
    if not held:
        template = K.createVecRight()
        deflation = rigid_mode_vecs(template, eb.owned_node_coordinates())
        res = null_space_residuals(K, deflation)
        if res.max() > NULL_SPACE_TOL:
            raise MeshError(
                f"{body.source}: rigid-body modes are not in the stiffness null space "
                f"(max residual {res.max():.2e}, tol {NULL_SPACE_TOL:.0e}); is the mesh valid?"
            )
    t2 = time.perf_counter()
    try:
        result = solve_eigen(K, M, n, deflation=deflation, options=options, progress=progress)
    except NumericalError as exc:
        if eb.thin is None or not eb.thin.findings:
            raise
        # The mesh check found why (reference.thin_body): say so with the solver's measurement.
        raise NumericalError(f"{exc} — likely cause: {eb.thin.hint}") from None
    timings["eigen"] = time.perf_counter() - t2
    rigid = None
    low = result.frequencies_hz < RIGID_FREQUENCY_HZ
    if low.any():
        what = "free body" if not held else f"body fixed at {', '.join(held)}"
        raise MeshError(
            f"{body.source}: {int(low.sum())} mode(s) below {RIGID_FREQUENCY_HZ * 1e3:.0f} mHz in the {what} "
            f"(lowest {result.frequencies_hz[0]:.3g} Hz): a mechanism — unconnected volumes or too few supports"
        )
    if not held:
        rigid = len(deflation)
    return ModalAnalysis(eb, result, held, rigid, timings)
