"""The one place that knows which DOLFINx is running.

nomo supports DOLFINx 0.5.2 (Debian 12) and 0.9 (Debian 13); 0.10/0.11 changes
known from upstream are prepared where cheap (``dolfinx.io.gmsh`` replacing
``gmshio``, ``model_to_mesh`` returning a named tuple, ``assemble_matrix``'s
diagonal keyword renamed). Every other module calls these functions and never
branches on the version. The differences handled here: 0.9 replaced
``VectorFunctionSpace``/``FunctionSpace`` by ``functionspace`` with a shape
tuple, renamed ``jit_params`` to ``jit_options`` (and the JIT's default table
``DOLFINX_DEFAULT_JIT_PARAMETERS`` to ``DOLFINX_DEFAULT_JIT_OPTIONS``), and
raises when a topology connectivity is read before it is created.
"""
from __future__ import annotations

import logging
import sys
import time

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import dolfinx.geometry
import dolfinx.io
import dolfinx.jit
import numpy as np
from petsc4py import PETSc

VERSION: tuple[int, int, int] = tuple(int(p) for p in dolfinx.__version__.split(".")[:3])  # type: ignore[assignment]
_V09 = VERSION >= (0, 9, 0)
_V010 = VERSION >= (0, 10, 0)
SCALAR = PETSc.ScalarType

# FFCx 0.9 calls logging.captureWarnings(True) when imported: every warnings.warn (nomo's warnings about
# poor cells, a recomputed cache entry) then goes to the "py.warnings" logger, where nothing prints it.
# Give warnings back to the warnings module (and to the display `nomo` installed before this import).
logging.captureWarnings(False)

if "gmsh" in sys.modules:   # DOLFINx's io imported gmsh, which sets SIGINT to SIG_DFL (see meshes.session)
    from meshes.session import keep_ctrl_c

    keep_ctrl_c()

if VERSION < (0, 9, 0):
    # The 0.5 JIT logs every compiler call at INFO level on the root logger.
    # ffcx calls logging.basicConfig() and setuptools' compiler log then reaches
    # the root handler at INFO: keep that handler to warnings and errors.
    for _handler in logging.getLogger().handlers:
        _handler.setLevel(logging.WARNING)


# The JIT's wait for a form another process is compiling. FFCx marks a form as "being compiled" by
# creating its .c file and makes every other process wait for the finished module for `timeout`
# seconds (default 10), then raise TimeoutError. Two runs on one machine with an empty cache (two
# `mpirun` jobs, a test suite beside another, a benchmark) compile the same forms at once, and on a
# loaded 2-core machine one large form takes a minute: the waiting run failed. Wait up to 15 minutes
# instead (a compile that dies leaves its .c behind; FFCx's error then names the file to remove).
JIT_TIMEOUT_S = 900
_jit_defaults = getattr(dolfinx.jit, "DOLFINX_DEFAULT_JIT_OPTIONS", None) \
    or getattr(dolfinx.jit, "DOLFINX_DEFAULT_JIT_PARAMETERS", None)
if _jit_defaults is not None and "timeout" in _jit_defaults:
    _value, _doc = _jit_defaults["timeout"]
    _jit_defaults["timeout"] = (max(int(_value), JIT_TIMEOUT_S), _doc)


def _gmsh_io():
    if _V010:
        import dolfinx.io.gmsh as gmsh_io  # 0.10 renamed gmshio
    else:
        from dolfinx.io import gmshio as gmsh_io
    return gmsh_io


# ---------------------------------------------------------------- spaces
def vector_space(mesh, degree: int, family: str = "Lagrange"):
    """Vector-valued (3 components) Lagrange space of the given degree."""
    if _V09:
        return dolfinx.fem.functionspace(mesh, (family, degree, (mesh.geometry.dim,)))
    return dolfinx.fem.VectorFunctionSpace(mesh, (family, degree))


def scalar_space(mesh, family: str, degree: int):
    """Scalar space, e.g. ("DG", 0) for piecewise-constant material fields."""
    if _V09:
        return dolfinx.fem.functionspace(mesh, (family, degree))
    return dolfinx.fem.FunctionSpace(mesh, (family, degree))


def tensor_space(mesh, family: str, degree: int):
    """3x3 tensor-valued space (stresses)."""
    if _V09:
        d = mesh.geometry.dim
        return dolfinx.fem.functionspace(mesh, (family, degree, (d, d)))
    return dolfinx.fem.TensorFunctionSpace(mesh, (family, degree))


def cell_dofs(V) -> np.ndarray:
    """(n_local_cells, dofs per cell) array of the dofmap (block indices)."""
    lst = V.dofmap.list
    if hasattr(lst, "array") and not isinstance(lst, np.ndarray):  # 0.5: AdjacencyList
        return np.asarray(lst.array).reshape(len(lst.offsets) - 1, -1)
    return np.asarray(lst)


def space_degree(V) -> int:
    """Polynomial degree of a (vector) Lagrange space's element."""
    e = V.ufl_element()
    deg = getattr(e, "degree", None)  # 0.5 (ufl element): a method; 0.9 (basix.ufl): a property
    return int(deg() if callable(deg) else deg)


def geometry_degree(mesh) -> int:
    """Polynomial degree of the coordinate element (1 or 2)."""
    cmap = mesh.geometry.cmap
    return int(cmap.degree if not callable(getattr(cmap, "degree", None)) else cmap.degree())


def cell_name(mesh) -> str:
    """'tetrahedron' or 'hexahedron'."""
    return mesh.topology.cell_type.name


def interpolation_points(V):
    """Interpolation points of V's element on the reference cell (a property or a method, by version)."""
    pts = V.element.interpolation_points
    return pts() if callable(pts) else pts


# ---------------------------------------------------------------- mesh from gmsh
def model_to_mesh(model, comm, rank: int = 0, gdim: int = 3):
    """gmsh model on rank ``rank`` -> (mesh, cell_tags, facet_tags) on every rank of ``comm``."""
    gmsh_io = _gmsh_io()
    out = gmsh_io.model_to_mesh(model, comm, rank, gdim=gdim)
    if hasattr(out, "mesh"):  # 0.10+: MeshData named tuple
        return out.mesh, out.cell_tags, out.facet_tags
    return out[0], out[1], out[2]


def create_connectivity(mesh, d0: int, d1: int) -> None:
    """Create the mesh topology's connectivity d0 → d1 (entity dimensions)."""
    # 0.9+ raises when a connectivity is read before it exists; create it explicitly.
    mesh.topology.create_connectivity(d0, d1)


# ---------------------------------------------------------------- forms and assembly
# Seconds spent creating compiled forms and expressions (FFCx code generation and the C compiler on
# the first run; loading the cached module after), and how many: a run reports its JIT time apart
# from the solve (jit_time()).
_JIT = {"seconds": 0.0, "forms": 0}


def jit_time() -> tuple[float, int]:
    """(seconds, number) of the compiled forms and expressions created so far in this process."""
    return _JIT["seconds"], _JIT["forms"]


def _timed(make):
    t = time.perf_counter()
    try:
        return make()
    finally:
        _JIT["seconds"] += time.perf_counter() - t
        _JIT["forms"] += 1


def form(ufl_form, jit_options: dict | None = None):
    """The compiled DOLFINx form of a UFL form; ``jit_options`` passed under the version's keyword."""
    if jit_options is None:
        return _timed(lambda: dolfinx.fem.form(ufl_form))
    if _V09:
        return _timed(lambda: dolfinx.fem.form(ufl_form, jit_options=jit_options))
    return _timed(lambda: dolfinx.fem.form(ufl_form, jit_params=jit_options))


def assemble_matrix(a, bcs=(), diagonal: float = 1.0) -> PETSc.Mat:
    """Assembled PETSc matrix; rows/columns of Dirichlet DOFs get ``diagonal``."""
    # The diagonal keyword changed name in 0.10 (diag): pass it positionally.
    A = dolfinx.fem.petsc.assemble_matrix(a, list(bcs), diagonal)
    A.assemble()
    return A


def assemble_vector(L) -> PETSc.Vec:
    """Assembled PETSc vector with ghost contributions added (not yet BC-modified)."""
    b = dolfinx.fem.petsc.assemble_vector(L)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    return b


def apply_lifting(b, a_forms, bcs_per_form, x0=None, scale: float = 1.0) -> None:
    """Lift the Dirichlet values into b: b ← b − scale · A_j (g_j − x0_j) for each form A_j and its bcs."""
    args = [b, a_forms, bcs_per_form]
    if x0 is not None:
        args.append(x0)
        args.append(scale)  # 'scale' (0.5) became 'alpha' (0.9): positional on all versions
    dolfinx.fem.petsc.apply_lifting(*args)


def set_bc(b, bcs, x0=None, scale: float = 1.0) -> None:
    """Set b's owned Dirichlet entries to the values g of ``bcs``, or to scale · (g − x0) when ``x0`` is given."""
    if x0 is None:
        dolfinx.fem.petsc.set_bc(b, list(bcs))
    else:
        dolfinx.fem.petsc.set_bc(b, list(bcs), x0, scale)


def petsc_vec(u) -> PETSc.Vec:
    """The PETSc Vec that wraps a Function's values (shares memory)."""
    return u.x.petsc_vec if _V09 else u.vector


def new_petsc_vec(V) -> PETSc.Vec:
    """A fresh PETSc Vec with V's parallel layout (owned + ghosts), zeroed."""
    # The Function's Vec wraps the Function's memory without owning it: keep the
    # Function alive until the copy is made (a temporary is freed first and the
    # copy then reads freed memory: NaNs seen on 0.5.2).
    u = dolfinx.fem.Function(V)
    vec = petsc_vec(u).copy()
    del u
    return vec


# ---------------------------------------------------------------- geometry
def bb_tree(mesh):
    """Bounding-box tree of the mesh's cells."""
    tdim = mesh.topology.dim
    if _V09:
        return dolfinx.geometry.bb_tree(mesh, tdim)
    return dolfinx.geometry.BoundingBoxTree(mesh, tdim)


def compute_collisions(tree, points):
    """Cells of ``tree`` whose bounding boxes contain each of ``points`` ((n, 3), m): an adjacency list."""
    if _V09:
        return dolfinx.geometry.compute_collisions_points(tree, points)
    return dolfinx.geometry.compute_collisions(tree, points)


# ---------------------------------------------------------------- output
def write_xdmf(path: str, mesh, functions_by_time: list[tuple[float, list]], meshtags=()) -> None:
    """Write the mesh and Functions (at the given 'times', e.g. mode indices) to XDMF.

    XDMF stores point values on the mesh's own geometry: 0.9 raises for a
    function whose degree differs from the mesh's (0.5 silently writes vertex
    values), so every function is interpolated into a vector Lagrange space of
    the geometry's degree first, on all versions.
    """
    gdeg = geometry_degree(mesh)
    spaces: dict = {}
    with dolfinx.io.XDMFFile(mesh.comm, path, "w") as xdmf:
        xdmf.write_mesh(mesh)
        for tags in meshtags:
            if _V09:
                xdmf.write_meshtags(tags, mesh.geometry)
            else:
                xdmf.write_meshtags(tags)
        for t, funcs in functions_by_time:
            for u in funcs:
                key = (u.name, u.function_space.dofmap.index_map_bs)
                if key not in spaces:
                    bs = u.function_space.dofmap.index_map_bs
                    W = vector_space(mesh, gdeg) if bs == mesh.geometry.dim else scalar_space(mesh, "Lagrange", gdeg)
                    w = dolfinx.fem.Function(W, name=u.name)
                    spaces[key] = w
                w = spaces[key]
                w.interpolate(u)
                w.x.scatter_forward()
                xdmf.write_function(w, float(t))


def versions() -> dict[str, str]:
    """Library versions for provenance and `nomo info --system`."""
    import petsc4py
    import slepc4py
    import ufl

    out = {
        "dolfinx": dolfinx.__version__,
        "ufl": getattr(ufl, "__version__", "?"),
        "petsc": ".".join(str(v) for v in PETSc.Sys.getVersion()),
        "petsc4py": petsc4py.__version__,
        "slepc4py": slepc4py.__version__,
    }
    try:
        from slepc4py import SLEPc

        out["slepc"] = ".".join(str(v) for v in SLEPc.Sys.getVersion())
    except Exception as exc:  # noqa: BLE001 - provenance only
        out["slepc"] = f"unavailable ({exc})"
    out["numpy"] = np.__version__
    return out


# ---------------------------------------------------------------- values at quadrature points
def quadrature_rule(mesh, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """(points (q, tdim), weights (q,)) of basix's default rule of ``degree`` on the mesh's reference cell.

    The rule FFCx uses for ``metadata={"quadrature_degree": degree}`` on 0.5 and 0.9 (both call
    basix.make_quadrature with the default rule type).
    """
    import basix

    cell = getattr(basix.CellType, cell_name(mesh))  # basix.cell.string_to_type is gone in 0.9
    points, weights = basix.make_quadrature(cell, int(degree))
    return np.asarray(points, dtype=np.float64), np.asarray(weights, dtype=np.float64)


def expression(ufl_expr, points: np.ndarray):
    """A compiled dolfinx.fem.Expression of ``ufl_expr`` at reference ``points`` (q, tdim)."""
    return _timed(lambda: dolfinx.fem.Expression(ufl_expr, points))


def eval_expression(expr, mesh, cells) -> np.ndarray:
    """(len(cells), q * value_size) values of ``expr`` on local ``cells`` (point-major, then components)."""
    cells = np.asarray(cells, dtype=np.int32)
    if _V09:
        return expr.eval(mesh, cells)  # 0.9 takes the mesh first
    return expr.eval(cells)


def jit_cache_dir() -> str:
    """The folder DOLFINx's JIT compiles forms into (its ``cache_dir`` option: $XDG_CACHE_HOME/fenics, ~/.cache/fenics)."""
    get = getattr(dolfinx.jit, "get_options", None) or getattr(dolfinx.jit, "get_parameters")
    return str(get()["cache_dir"])


def check_jit_cache() -> None:
    """InputError naming the JIT cache folder, HOME / XDG_CACHE_HOME and the fix unless forms can be compiled there.

    Every FE command compiles forms (FFCx) into that folder; one that cannot be written would fail
    with a PermissionError traceback deep in the JIT. Checked before the work starts.
    """
    import os
    import tempfile

    from core.errors import InputError

    folder = jit_cache_dir()
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".nomo-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        where = ("XDG_CACHE_HOME=" + os.environ["XDG_CACHE_HOME"]) if os.environ.get("XDG_CACHE_HOME") \
            else f"HOME={os.environ.get('HOME', '(unset)')}"
        raise InputError(f"the DOLFINx JIT cache folder '{folder}' (from {where}) is not writable ({exc.strerror}): "
                         "forms cannot be compiled; set XDG_CACHE_HOME (or HOME) to a writable folder, e.g. "
                         "XDG_CACHE_HOME=/tmp/$USER-cache nomo ...") from None
