"""Deformed bodies over time: the node positions of every body rebuilt from a run's states.

A floating-frame body's material point X (body frame, the modal data file's node) is at

    x(t) = r(t) + A(t) (X + Φ(X) q(t))

with r the frame origin, A = A(p) the frame's rotation (body -> inertial), q the modal
coordinates and Φ(X) the mode shapes at X (/modes/shapes rows of the node). The field output
keeps the two parts apart: the rigidly placed node r + A X and the deformation A Φ q in inertial
axes, so that a viewer shows the deformation magnified by any factor s as r + A X + s A Φ q.

A body is drawn with the cells of its modal data file (/mesh/cells: corner nodes, VTK order;
only the corner nodes are kept) or, for a rigid body with no mesh, as the box of uniform density
with its mass, centre of mass and principal inertia.

States between two recorded output times are interpolated linearly (r, q) and by normalised
linear interpolation of the quaternion (exact at the recorded times: sample at multiples of the
output step for exact frames).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import InputError
from multibody.rotations import quaternion_to_matrix

#: the faces of each cell type, VTK corner order (outward normals for positively oriented cells)
CELL_FACES = {
    "hexahedron": ((0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)),
    "tetrahedron": ((0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)),
}
CORNERS = {8: "hexahedron", 4: "tetrahedron"}


@dataclass(frozen=True)
class BodyShape:
    """What a field output draws of one body (body frame, SI units).

    nodes (k, 3) m; cells (c, 4 | 8) indices into nodes (VTK order); cell_type "hexahedron" |
    "tetrahedron"; modes (k, 3, m) the mode shapes at the nodes (m = 0: rigid); node_ids (k,) the
    nodes' indices into the modal data file's /mesh/node_coordinates (-1 for a box); kind "mesh" | "box".
    """

    name: str
    nodes: np.ndarray
    cells: np.ndarray
    cell_type: str
    modes: np.ndarray
    node_ids: np.ndarray
    kind: str = "mesh"

    @property
    def n_modes(self) -> int:
        """Number m of mode shapes (0: drawn rigid)."""
        return int(self.modes.shape[2])

    def boundary_faces(self) -> np.ndarray:
        """(f, 3 | 4) the faces on the body's surface (those of one cell only), node indices, outward order."""
        local = np.asarray(CELL_FACES[self.cell_type])
        faces = self.cells[:, local].reshape(-1, local.shape[1])
        key = np.sort(faces, axis=1)
        _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        return faces[counts[np.asarray(inverse).reshape(-1)] == 1]


def mesh_shape(data, name: str, n_modes: int) -> BodyShape:
    """The shape of body ``name`` from its modal data (a ModalData): its cells, corner nodes and ``n_modes`` modes.

    n_modes: the body's modal coordinates (0: drawn rigid; else all of the file's modes, as the scene builds it).
    """
    src = data.source or "modal data"
    if "/mesh/cells" not in data:
        raise InputError(f"{src}: no /mesh/cells (the cells' corner nodes), so body '{name}' cannot be drawn: the "
                         "file was written by an older nomo; delete it (a scene's cache recomputes it) or run "
                         "`nomo reduce` again")
    cells = np.asarray(data["/mesh/cells"], dtype=np.int64)
    ids, local = np.unique(cells, return_inverse=True)
    X = np.asarray(data["/mesh/node_coordinates"], dtype=float)[ids]
    if n_modes:
        if "/modes/shapes" not in data:
            raise InputError(f"{src}: no /modes/shapes, so the deformation of body '{name}' cannot be drawn: set "
                             "options.mode_shapes = true in its body file")
        if n_modes != data.n_modes:
            raise InputError(f"body '{name}' has {n_modes} modal coordinates, its file {src} {data.n_modes} modes: "
                             "field output draws bodies built with all of their file's modes")
        Phi = np.asarray(data["/modes/shapes"], dtype=float).reshape(-1, 3, data.n_modes)[ids]
    else:
        Phi = np.zeros((ids.size, 3, 0))
    return BodyShape(name, X, np.asarray(local).reshape(cells.shape), CORNERS[cells.shape[1]], Phi, ids)


def box_shape(name: str, inertia) -> BodyShape:
    """The uniform box of a rigid body's mass, centre of mass and principal inertia (a BodyInertia), 8 nodes.

    Edges a_i from I_i = m (a_j² + a_k²)/12 about the principal axes through the centre of mass; a body
    with no inertia (a point mass) is drawn as a cube of 1 % of 1 m.
    """
    m = inertia.mass
    c = inertia.centre_of_mass
    Ic = inertia.inertia - m * (c @ c * np.eye(3) - np.outer(c, c))
    ev, axes = np.linalg.eigh(0.5 * (Ic + Ic.T))
    edges = np.sqrt(np.maximum(6.0 * (ev.sum() - 2.0 * ev) / m, 0.0))
    edges = np.where(edges > 0, edges, max(edges.max(), 0.01))
    corners = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)],
                       dtype=float) - 0.5
    nodes = c + (corners * edges) @ axes.T
    if np.linalg.det(axes) < 0:            # keep the hexahedron positively oriented
        nodes = nodes[[0, 3, 2, 1, 4, 7, 6, 5]]
    return BodyShape(name, nodes, np.arange(8)[None, :], "hexahedron", np.zeros((8, 3, 0)), np.full(8, -1), "box")


def body_shape(body, data=None) -> BodyShape:
    """The shape of a multibody Body: the mesh of its modal data (ModalData, when given) or its inertia's box."""
    if data is not None:
        return mesh_shape(data, body.name, body.n_modes)
    return box_shape(body.name, body.inertia)


# ------------------------------------------------------------------ sampling a run
def frame_times(t0: float, t_end: float, dt: float) -> np.ndarray:
    """t0, t0 + dt, ... up to t_end (included when a whole number of dt away, to 1e-9 dt)."""
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"field output step {dt!r} s: give a positive number (--fields-dt)")
    n = int(np.floor((t_end - t0) / dt + 1e-9))
    return t0 + dt * np.arange(n + 1)


def body_states(result, name: str, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r (T, 3), A (T, 3, 3), q (T, m)) of body ``name`` at ``times`` from a SimulationResult's recorded states.

    Between recorded times: r and q linear, the quaternion normalised-linear (nlerp); times outside the
    recorded range are refused.
    """
    t = np.asarray(result.t, dtype=float)
    times = np.asarray(times, dtype=float)
    span = 1e-9 * max(1.0, abs(t[-1]))
    if times.size and (times.min() < t[0] - span or times.max() > t[-1] + span):
        raise InputError(f"field output times {times.min():g} to {times.max():g} s lie outside the run "
                         f"({t[0]:g} to {t[-1]:g} s)")
    if name not in result.layout:
        raise InputError(f"no body '{name}' in the run (bodies: {', '.join(result.layout)})")
    b = result.body(name)
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, max(t.size - 2, 0))
    if t.size == 1:
        w = np.zeros(times.size)
        k1 = k
    else:
        k1 = k + 1
        w = np.clip((times - t[k]) / (t[k1] - t[k]), 0.0, 1.0)
    lin = (lambda a: (1.0 - w)[:, None] * a[k] + w[:, None] * a[k1])
    p0, p1 = b["p"][k], b["p"][k1]
    p1 = np.where(np.einsum("ij,ij->i", p0, p1)[:, None] < 0, -p1, p1)
    p = (1.0 - w)[:, None] * p0 + w[:, None] * p1
    p /= np.linalg.norm(p, axis=1)[:, None]
    return lin(b["r"]), quaternion_to_matrix(p), lin(b["q"])


def placed(shape: BodyShape, r: np.ndarray, A: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r + A X, A Φ q): the rigidly placed nodes and the deformation in inertial axes, each (T, k, 3), m.

    r (T, 3), A (T, 3, 3), q (T, m) as :func:`body_states` gives them (m may exceed the shape's modes only
    when it has none: a body drawn rigid).
    """
    rigid = r[:, None, :] + np.einsum("tab,kb->tka", A, shape.nodes)
    if shape.n_modes == 0:
        return rigid, np.zeros_like(rigid)
    u = np.einsum("kbm,tm->tkb", shape.modes, q[:, :shape.n_modes])
    return rigid, np.einsum("tab,tkb->tka", A, u)
