"""A-priori check of a thin body's mesh: shear locking of linear elements, conditioning of flat cells.

Solid elements of degree 1 (linear tetrahedra, trilinear hexahedra) cannot bend without
parasitic shear: in a body whose bending governs (a plate, a strip, a slender bar) their
bending stiffness comes out too large by a factor that grows with the square of the cells'
aspect ratio (in-plane size over the layer thickness) — *shear locking*. Measured with
`nomo modes`: a 1 m × 20 mm × 1 mm steel strip clamped at one end, 20 mm cells, one layer
(aspect 20): 14.8 Hz (tetrahedra) and 10.4 Hz (hexahedra) against 0.8355 Hz from beam theory
(1.8751²/2π·√(EI/ρAL⁴)); degree 2 on the same meshes gives 0.839 and 0.837 Hz. Quadratic
elements do not lock, but cells far wider than thick make K ill-conditioned (its condition
number grows with the aspect ratio squared): on that strip the P2 tetrahedra's eigen residual
is 4e-7, near the 1e-6 limit of reduction.eigen, which thinner cells exceed.

The check (no solve; the node coordinates only): the principal axes of the body's nodes give
its length L (largest extent) and thickness t (smallest); each cell's extents along those axes
give its aspect ratio a/b (largest in-plane extent over the extent along the thickness) and the
layers through the thickness t/b (means over the cells). A body with L/t ≥ ``SLENDER`` is thin;
on it, degree 1 with aspect ratio above ``LOCKING_ASPECT`` is warned about as locking, and any
degree with aspect above ``FLAT_ASPECT`` as ill-conditioned, both with the fix.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from core.errors import NumericalWarning
from reference import dolfinx_compat as dfx

SLENDER = 10.0
LOCKING_ASPECT = 2.0
FLAT_ASPECT = 10.0


@dataclass(frozen=True)
class ThinBodyReport:
    """What the check measured: slenderness L/t, thickness t (m), mean cell aspect a/b, layers t/b, findings."""

    slenderness: float
    thickness: float
    aspect: float
    layers: float
    degree: int
    cell_type: str
    findings: tuple[str, ...] = ()

    @property
    def hint(self) -> str:
        """The findings as one sentence to append to a solver error ('' when there are none)."""
        return " ".join(self.findings)


def thin_body_report(V, degree: int) -> ThinBodyReport:
    """Measure the body of displacement space ``V`` (collective) and say what its mesh risks at ``degree``."""
    mesh = V.mesh
    comm = mesh.comm
    X = V.tabulate_dof_coordinates()
    n_owned = V.dofmap.index_map.size_local
    own = X[:n_owned]
    n = comm.allreduce(len(own))
    mean = comm.allreduce(own.sum(axis=0)) / n
    cov = comm.allreduce((own - mean).T @ (own - mean)) / n
    _, axes = np.linalg.eigh(cov)                     # ascending: axes[:, 0] is the thickness direction
    axes = np.ascontiguousarray(axes[:, ::-1])        # largest first
    # Sign-fix the axes (eigh's signs are arbitrary): extents do not depend on them, but keep runs alike.
    axes *= np.where(axes[np.argmax(np.abs(axes), axis=0), range(3)] < 0, -1.0, 1.0)
    proj = own @ axes
    lo = np.min(comm.allgather(proj.min(axis=0) if len(proj) else np.full(3, np.inf)), axis=0)
    hi = np.max(comm.allgather(proj.max(axis=0) if len(proj) else np.full(3, -np.inf)), axis=0)
    extent = hi - lo
    L, t = float(extent[0]), float(extent[2])
    n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
    cells = dfx.cell_dofs(V)[:n_cells]
    P = (X @ axes)[cells]                             # (cells, nodes per cell, 3)
    ext = P.max(axis=1) - P.min(axis=1)
    b = np.maximum(ext[:, 2], 1e-300)
    a = np.maximum(ext[:, 0], ext[:, 1])
    total = comm.allreduce(n_cells)
    aspect = comm.allreduce(float(np.sum(a / b))) / total
    layers = t / (comm.allreduce(float(np.sum(b))) / total)
    cell = dfx.cell_name(mesh)
    findings = []
    if L / t >= SLENDER and degree == 1 and aspect > LOCKING_ASPECT:
        findings.append(
            f"thin body (length/thickness {L / t:.3g}, {layers:.2g} element layer(s) through the {t:.3g} m "
            f"thickness, cells {aspect:.3g}× wider than thick) with linear (degree-1) {cell} elements: they lock "
            "in bending (shear locking), so bending modes and deflections come out too stiff (17× on a 1 m × 1 mm "
            "strip with one layer); use quadratic elements (--degree 2, [element] degree = 2), best with "
            "hexahedra (hex = true), or more layers through the thickness (--layers) with the in-plane size "
            "near the layer thickness")
    if L / t >= SLENDER and aspect > FLAT_ASPECT:
        findings.append(
            f"cells {aspect:.3g}× wider than thick on a thin body (length/thickness {L / t:.3g}): the stiffness "
            "matrix loses about 2·log10(aspect) digits, and eigen residuals or static solves may fail their "
            "accuracy checks; use " + ("" if cell == "hexahedron" else "hexahedra (hex = true) with ")
            + "an in-plane size nearer the thickness, or more layers through the thickness (--layers)")
    return ThinBodyReport(L / t, t, aspect, layers, degree, cell, tuple(findings))


def warn_thin_body(V, degree: int, progress=None) -> ThinBodyReport:
    """:func:`thin_body_report`, with each finding as a NumericalWarning (rank 0) and a progress line."""
    report = thin_body_report(V, degree)
    for f in report.findings:
        if V.mesh.comm.rank == 0:
            warnings.warn(f, NumericalWarning, stacklevel=3)
        if progress:
            progress("warning: " + f)
    return report

