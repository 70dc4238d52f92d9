"""The quadrature degree of every form kind (reference/quadrature.py) integrates its form exactly on affine cells.

Each form is assembled on a sheared, shifted box of affine cells (tetrahedra, or parallelepiped
hexahedra: an affine map of the unit cube), with two materials in alternate cells and random
displacement fields, once with the chosen rule and once with a rule 4 degrees higher. Both rules
integrate a polynomial of the form's degree exactly, so the results agree to round-off: sums of
a few hundred products of O(1) terms, ~1e-14 of the largest entry; EXACT = 1e-11 leaves room for
the accumulation and no room for a quadrature error. Where the rule is the integrand's own degree
(not the rule of M, see the module docstring), the next rule with fewer points must miss: its
error is a fraction of the entries (the box has 2 cells a side, no small parameter), far above
MISSED = 1e-8.
"""
from __future__ import annotations

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI

from reference import dolfinx_compat as dfx
from reference import quadrature
from reference.body_mesh import BodyMesh
from reference.elasticity import elastic_body, mass_form, stiffness_form
from reference.geometric_stiffness import GeometricStiffness
from reference.inertia_forms import BodyLoad, rigid_inertia
from reference.interfaces import interface
from reference.stress_modes import CellStress

pytestmark = pytest.mark.filterwarnings("ignore:Number of integration points")  # the higher rules, on purpose

EXACT = 1e-11
MISSED = 1e-8
HIGHER = 4
# x -> A x + b: a general affine map (no axis stays a symmetry axis, no entry is zero)
SHEAR = np.array([[1.0, 0.3, 0.1], [0.2, 0.8, -0.25], [0.05, 0.15, 0.6]])
SHIFT = np.array([0.4, -0.2, 0.7])
CELLS = {"tetrahedron": dolfinx.mesh.CellType.tetrahedron, "hexahedron": dolfinx.mesh.CellType.hexahedron}


def _body(cell: str, p: int):
    mesh = dolfinx.mesh.create_box(MPI.COMM_WORLD, [np.zeros(3), np.ones(3)], [2, 2, 2], CELLS[cell])
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    face = dolfinx.mesh.locate_entities_boundary(mesh, tdim - 1, lambda x: np.isclose(x[0], 0.0))
    facet_tags = dolfinx.mesh.meshtags(mesh, tdim - 1, np.sort(face).astype(np.int32),
                                       np.ones(face.size, dtype=np.int32))
    n_cells = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    cells = np.arange(n_cells, dtype=np.int32)
    cell_tags = dolfinx.mesh.meshtags(mesh, tdim, cells, (1 + cells % 2).astype(np.int32))
    mesh.geometry.x[:] = mesh.geometry.x @ SHEAR.T + SHIFT
    body = BodyMesh(mesh, cell_tags, facet_tags, {"steel": 1, "aluminium": 2}, {"face": 1}, source="affine box")
    return elastic_body(body, degree=p)


def _random_vec(eb, seed):
    u = eb.function("u")
    u.x.array[:] = np.random.default_rng(seed).uniform(-1.0, 1.0, u.x.array.size)
    return dfx.petsc_vec(u).copy()


def _matrix(A) -> np.ndarray:
    return np.asarray(A.getValuesCSR()[2]).copy()   # same sparsity at every degree: compare the values


def _evaluate(kind: str, eb, degree: int) -> np.ndarray:
    """The form of ``kind`` assembled with quadrature ``degree``, as one array of numbers."""
    if kind == "mass":
        return _matrix(dfx.assemble_matrix(mass_form(eb, degree)))
    if kind == "stiffness":
        return _matrix(dfx.assemble_matrix(stiffness_form(eb, degree)))
    if kind == "geometric_stiffness":
        return _matrix(GeometricStiffness(eb, degree=degree).assemble(_random_vec(eb, 1)))
    if kind == "stress":
        return CellStress(eb, degree)(_random_vec(eb, 2)).ravel()
    if kind == "body_load":
        rng = np.random.default_rng(3)
        return BodyLoad(eb, degree).assemble(rng.normal(size=3), rng.normal(size=(3, 3))).getArray().copy()
    if kind == "rigid_inertia":
        m, S, inertia = rigid_inertia(eb, degree)
        return np.concatenate([[m], S, inertia.ravel()])
    if kind == "interface":
        iface = interface(eb, "face", degree=degree)
        return np.concatenate([[iface.area], iface.centroid, iface.J.ravel()]
                              + [c.getArray() for c in iface.columns])
    raise AssertionError(kind)


def _fewer_points(cell: str, degree: int) -> int | None:
    """The largest degree whose rule has fewer points than ``degree``'s (None: there is none)."""
    if cell == "hexahedron":      # Gauss–Jacobi: d // 2 + 1 points per direction
        lower = 2 * (degree // 2) - 1
    else:
        lower = degree - 1
        while lower >= 0 and lower > 0 and quadrature_points(cell, lower) == quadrature_points(cell, degree):
            lower -= 1
    if lower < 0 or quadrature_points(cell, lower) >= quadrature_points(cell, degree):
        return None
    return lower


def quadrature_points(cell: str, degree: int) -> int:
    import basix

    return len(basix.make_quadrature(getattr(basix.CellType, cell), degree)[1])


def _check(cell: str, p: int):
    eb = _body(cell, p)
    for kind in quadrature.KINDS:
        q = quadrature.quadrature_degree(eb, kind)
        exact = _evaluate(kind, eb, q + HIGHER)
        scale = np.abs(exact).max()
        err = np.abs(_evaluate(kind, eb, q) - exact).max() / scale
        assert err < EXACT, f"{cell} P/Q{p} {kind}: degree {q} is off the degree-{q + HIGHER} result by {err:.1e}"
        lower = _fewer_points(cell, q)
        if kind in quadrature.RULE_OF or lower is None:
            continue
        miss = np.abs(_evaluate(kind, eb, lower) - exact).max() / scale
        assert miss > MISSED, (f"{cell} P/Q{p} {kind}: the smaller degree-{lower} rule is exact too "
                               f"(error {miss:.1e}): degree {q} over-integrates")


def test_default_element_degrees_are_exact_and_minimal():
    """Q2 hexahedra, nomo's default element."""
    _check("hexahedron", 2)


@pytest.mark.slow
@pytest.mark.parametrize("cell, p", [("hexahedron", 1), ("tetrahedron", 1), ("tetrahedron", 2)])
def test_other_element_degrees_are_exact_and_minimal(cell, p):
    _check(cell, p)


def test_degree_table():
    """The documented table (reference/quadrature.py) for the four elements."""
    want = {("hexahedron", 2): {"mass": 4, "stiffness": 4, "geometric_stiffness": 6, "stress": 2, "body_load": 4,
                                "rigid_inertia": 4, "interface": 3},
            ("tetrahedron", 1): {"mass": 2, "stiffness": 0, "geometric_stiffness": 0, "stress": 0, "body_load": 2,
                                 "rigid_inertia": 2, "interface": 2}}
    for (cell, p), degrees in want.items():
        assert {k: quadrature.degree_for(k, cell, p) for k in degrees} == degrees
    # curved (geometry degree 2) tetrahedra: raised by 2, K of P2 at the SVK rule 2p; hexahedra unchanged
    assert quadrature.degree_for("stiffness", "tetrahedron", 2, 2) == 4
    assert quadrature.degree_for("stiffness", "hexahedron", 2, 2) == 4
