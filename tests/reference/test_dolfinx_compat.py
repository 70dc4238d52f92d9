"""The DOLFINx version layer, exercised on whichever release is installed.

Every function of reference.dolfinx_compat is called here at least once, so
running this file under both Debian releases (CI does) covers every call site
that differs between DOLFINx 0.5.2 and 0.9.
"""
from __future__ import annotations

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from reference import dolfinx_compat as dfx
from reference.body_mesh import from_gmsh_model
from tests.tolerances import gamma

LX, LY, LZ = 0.3, 0.2, 0.1


def _box(gmsh, order=1, hexes=False):
    from meshes import gmsh_tools
    from meshes.options import MeshOptions

    gmsh.model.occ.addBox(0, 0, 0, LX, LY, LZ)
    gmsh.model.occ.synchronize()
    gmsh_tools.add_physical(3, [1], "steel")
    for _, s in gmsh.model.getEntities(2):
        c = gmsh.model.occ.getCenterOfMass(2, s)
        if abs(c[0]) < 1e-12:
            gmsh_tools.add_physical(2, [s], "x0")
    gmsh_tools.set_global_size(0.05)
    gmsh_tools.generate(MeshOptions(order=order))


@pytest.fixture(scope="module")
def box():
    return from_gmsh_model(MPI.COMM_WORLD, _box, source="box", check=False)


def test_version_is_supported():
    assert dfx.VERSION[:2] in ((0, 5), (0, 9), (0, 10), (0, 11)), dfx.VERSION


def test_mesh_and_tags(box):
    assert dfx.cell_name(box.mesh) == "tetrahedron"
    assert dfx.geometry_degree(box.mesh) == 1
    assert set(box.volumes) == {"steel"} and set(box.surfaces) == {"x0"}
    assert len(box.facet_tags.find(box.surfaces["x0"])) > 0


@pytest.mark.roundoff
def test_spaces_and_mass_matrix(box):
    """1ᵀ M 1 over each direction = rho * volume (consistent mass, exact for straight cells)."""
    V = dfx.vector_space(box.mesh, 2)
    assert V.dofmap.index_map_bs == 3
    Q = dfx.scalar_space(box.mesh, "DG", 0)
    assert dfx.cell_dofs(Q).shape[1] == 1
    T = dfx.tensor_space(box.mesh, "DG", 0)
    assert T.dofmap.index_map_bs == 9
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    M = dfx.assemble_matrix(dfx.form(7850.0 * ufl.inner(u, v) * ufl.dx), [], 1.0)
    ones = dfx.new_petsc_vec(V)
    n = ones.getLocalSize()
    arr = np.zeros(n)
    arr[0::3] = 1.0  # unit translation in x
    ones.setArray(arr)
    y = M.createVecLeft()
    M.mult(ones, y)
    # Exact in exact arithmetic (the mass form is integrated exactly on affine cells). Round-off: the sum of
    # the x-block's entries, computed from element entries of a few dozen operations each, then a product
    # row by row and a dot: within γ_m·Σ|M_ij| with m = (row nnz + rows + 64). P2 mass matrices have
    # negative entries, so Σ|M_ij| is the scale, not ρV (their ratio is computed). A mass form with the
    # wrong ρ or quadrature is O(1) or O(h²) off.
    indptr, indices, data = M.getValuesCSR()
    rows = np.arange(0, n, 3)
    abs_sum = sum(np.abs(data[indptr[i]:indptr[i + 1]][indices[indptr[i]:indptr[i + 1]] % 3 == 0]).sum() for i in rows)
    m = int(np.diff(indptr).max()) + len(rows) + 64
    assert y.dot(ones) == pytest.approx(7850.0 * LX * LY * LZ, rel=gamma(m) * abs_sum / (7850.0 * LX * LY * LZ))


def test_dirichlet_diagonal_and_vectors(box):
    V = dfx.vector_space(box.mesh, 1)
    fdim = box.mesh.topology.dim - 1
    dofs = dolfinx.fem.locate_dofs_topological(V, fdim, box.facets("x0"))
    bc = dolfinx.fem.dirichletbc(np.zeros(3, dtype=dfx.SCALAR), dofs, V)
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    a = dfx.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)
    A = dfx.assemble_matrix(a, [bc], 5.0)
    d = A.getDiagonal()
    bs = V.dofmap.index_map_bs
    owned = dofs[dofs < V.dofmap.index_map.size_local]
    local = d.getArray()
    for comp in range(bs):
        assert np.all(local[owned * bs + comp] == 5.0)   # the diagonal is set, not computed: exact
    L = dfx.form(ufl.inner(ufl.as_vector((0.0, 0.0, 1.0)), v) * ufl.dx)
    b = dfx.assemble_vector(L)
    dfx.apply_lifting(b, [a], [[bc]])
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    dfx.set_bc(b, [bc])
    assert np.all(b.getArray()[owned * bs + 2] == 0.0)   # set_bc writes the value 0: exact
    # Σ b = ∫ 1 dV = the volume, less the share of the x0 nodes that set_bc zeroed: about a half cell
    # layer, h/(2 LX) = 0.05/0.6 ≈ 8 % (P1), so 20 % (a load in the wrong direction or scaled is 100 % off).
    assert MPI.COMM_WORLD.allreduce(b.sum()) == pytest.approx(LX * LY * LZ * 1.0, rel=0.2)
    f = dolfinx.fem.Function(V)
    pv = dfx.petsc_vec(f)
    pv.set(2.0)
    assert np.all(f.x.array[: pv.getLocalSize()] == 2.0)  # same memory: bitwise


def test_point_location(box):
    tree = dfx.bb_tree(box.mesh)
    pts = np.array([[LX / 2, LY / 2, LZ / 2]])
    cells = dfx.compute_collisions(tree, pts)
    hits = len(cells.links(0))
    assert MPI.COMM_WORLD.allreduce(hits) >= 1


def test_interpolation_points(box):
    V = dfx.vector_space(box.mesh, 2)
    assert dfx.interpolation_points(V).shape[1] == 3


def test_xdmf_of_p2_on_p1_mesh(box, tmp_path):
    """0.9 refuses a P2 field on a P1 mesh; the layer interpolates first on every version."""
    V = dfx.vector_space(box.mesh, 2)
    u = dolfinx.fem.Function(V, name="mode_1")
    u.interpolate(lambda x: np.vstack([x[0] ** 2, x[1], 0 * x[2]]))
    path = str(tmp_path / "m.xdmf") if MPI.COMM_WORLD.size == 1 else "/tmp/nomo-test-m.xdmf"
    dfx.write_xdmf(path, box.mesh, [(1.0, [u]), (2.0, [u])], [box.facet_tags])
    text = open(path).read()
    assert "mode_1" in text and text.count("<Time") >= 2


def test_versions_for_provenance():
    v = dfx.versions()
    assert v["dolfinx"] == dolfinx.__version__ and v["petsc"] and v["slepc"]
