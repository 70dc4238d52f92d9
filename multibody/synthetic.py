"""Synthetic flexible bodies for tests, docs and benchmarks: lattice trusses reduced with scipy.

A lattice body is a grid of point masses (lumped, diagonal M) joined by
axial bars along the edges, face diagonals and body diagonals of every grid
cell (a stable 3-D truss, so it bends, twists and stretches like a solid).
Its modes come from scipy.linalg.eigh(K, M): free-free ("buckens": the six
rigid modes left out) or with the nodes of one interface held ("clamped").
The modal data (multibody reads it like a `nomo reduce` file, schema
nomo-modal/1) holds the floating-frame invariants computed from their
definitions node by node (reduction/invariants.py, with a diagonal M), the
interface motions Bᵀφ as the least-squares rigid fit of the interface nodes
(equal weights, reference point = the patch centroid), and optional Rayleigh
damping and unit geometric stiffness matrices of interface loads
(K_geo of the bar forces of a unit load, static solution).

Nothing here is used by the integrator itself; it gives tests a flexible
body whose every number is known without DOLFINx.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from reduction.modal_data import SCHEMA, ModalData, validate


@dataclass(frozen=True)
class Lattice:
    """Nodes (n, 3) m, lumped masses (n,) kg, bars (b, 2) node pairs with axial stiffness EA (b,) N."""

    nodes: np.ndarray
    masses: np.ndarray
    bars: np.ndarray
    EA: np.ndarray
    cells: np.ndarray | None = None    # (c, 8) the grid cells' corners, VTK hexahedron order (for field output)

    @property
    def n_dofs(self) -> int:
        """Number of DOFs, 3 per node."""
        return 3 * self.nodes.shape[0]

    def mass_matrix(self) -> np.ndarray:
        """Lumped mass matrix (3n, 3n), kg: each node's mass on its three DOFs."""
        return np.diag(np.repeat(self.masses, 3))

    def stiffness_matrix(self) -> np.ndarray:
        """Stiffness matrix (3n, 3n), N/m, node-major: per bar (EA/L) e eᵀ blocks."""
        n = self.n_dofs
        K = np.zeros((n, n))
        for (i, j), ea in zip(self.bars, self.EA):
            d = self.nodes[j] - self.nodes[i]
            L = np.linalg.norm(d)
            e = d / L
            k = ea / L * np.outer(e, e)
            for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
                K[3 * a:3 * a + 3, 3 * b:3 * b + 3] += s * k
        return K

    def geometric_stiffness_matrix(self, u: np.ndarray) -> np.ndarray:
        """K_geo of the bar forces N = EA ε of a displacement u (3n,): per bar (N/L)(I − e eᵀ) blocks."""
        n = self.n_dofs
        K = np.zeros((n, n))
        for (i, j), ea in zip(self.bars, self.EA):
            d = self.nodes[j] - self.nodes[i]
            L = np.linalg.norm(d)
            e = d / L
            N = ea * (e @ (u[3 * j:3 * j + 3] - u[3 * i:3 * i + 3])) / L
            k = N / L * (np.eye(3) - np.outer(e, e))
            for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
                K[3 * a:3 * a + 3, 3 * b:3 * b + 3] += s * k
        return K


def lattice(shape=(9, 3, 2), size=(1.0, 0.1, 0.05), mass: float = 1.0, EA: float = 1e5, origin=(0.0, 0.0, 0.0)):
    """A box lattice of shape (nx, ny, nz) nodes spanning ``size`` (m) from ``origin``; total mass (kg) shared
    equally; every bar with axial stiffness EA (N)."""
    nx, ny, nz = shape
    axes = [np.linspace(0.0, s, k) if k > 1 else np.zeros(1) for s, k in zip(size, shape)]
    grid = np.array(list(itertools.product(*axes)))            # x slowest: index = (ix * ny + iy) * nz + iz
    nodes = grid + np.asarray(origin, dtype=float)
    idx = np.arange(nx * ny * nz).reshape(nx, ny, nz)
    # every pair of corners of every grid cell: edges, face diagonals, body diagonals
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=3) if o > (0, 0, 0)]
    bars = []
    for ix, iy, iz in itertools.product(range(nx), range(ny), range(nz)):
        for dx, dy, dz in offsets:
            jx, jy, jz = ix + dx, iy + dy, iz + dz
            if 0 <= jx < nx and 0 <= jy < ny and 0 <= jz < nz:
                bars.append((idx[ix, iy, iz], idx[jx, jy, jz]))
    bars = np.array(bars, dtype=int)
    n = nodes.shape[0]
    cells = np.array([[idx[ix + a, iy + b, iz + c] for c in (0, 1) for a, b in ((0, 0), (1, 0), (1, 1), (0, 1))]
                      for ix, iy, iz in itertools.product(range(nx - 1), range(ny - 1), range(nz - 1))],
                     dtype=np.int64).reshape(-1, 8)
    return Lattice(nodes, np.full(n, mass / n), bars, np.full(len(bars), float(EA)), cells)


def rigid_fit(nodes: np.ndarray, patch: np.ndarray, U: np.ndarray, point=None):
    """(6, m): translation at ``point`` (default the patch centroid) and rotation of the least-squares rigid fit
    of the displacements U (3n, m) of the patch nodes (equal weights); and the point."""
    X = nodes[patch]
    c = X.mean(axis=0)
    p = c if point is None else np.asarray(point, dtype=float)
    r = X - c
    J = np.einsum("ki,ki->", r, r) * np.eye(3) - r.T @ r
    m = U.shape[1]
    Up = U.reshape(-1, 3, m)[patch]                            # (k, 3, m)
    t = Up.mean(axis=0)                                         # (3, m) at the centroid
    mom = np.einsum("kij,kj...->ki...", _levi(r), Up).sum(axis=0)   # Σ r × u  (3, m)
    rot = np.linalg.solve(J, mom)
    # translation at p: u(p) = t + θ × (p − c)
    tp = t + np.cross(rot.T, p - c).T
    return np.vstack([tp, rot]), p


def _levi(r):
    """(k, 3, 3) skew(r_k)."""
    out = np.zeros((r.shape[0], 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -r[:, 2], r[:, 1]
    out[:, 1, 0], out[:, 1, 2] = r[:, 2], -r[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -r[:, 1], r[:, 0]
    return out


def invariants(nodes: np.ndarray, masses: np.ndarray, Phi: np.ndarray) -> dict:
    """The /invariants datasets of point masses ``masses`` at ``nodes`` with modes Phi (3n, m) (definitions of
    reduction/invariants.py with M = diag(masses))."""
    n = nodes.shape[0]
    m = Phi.shape[1]
    ph = Phi.reshape(n, 3, m)                                   # φ_j at node k: ph[k, :, j]
    mk = masses
    X = nodes
    Xs = _levi(X)                                               # skew(x_k)
    mass = float(mk.sum())
    S = mk @ X
    inertia = np.einsum("k,kji,kjl->il", mk, Xs, Xs)          # Σ m skew(x)ᵀ skew(x)
    Ct = np.einsum("k,kaj->aj", mk, ph)
    Cr = np.einsum("k,kba,kbj->aj", mk, Xs, ph)                # x̃ᵀ M Φ
    Ps = np.stack([_levi(ph[:, :, j]) for j in range(m)], axis=1) if m else np.zeros((n, 0, 3, 3))  # (n, m, 3, 3)
    # Ψ̃ᵀMΨ̃ block (i, j) = Σ m skew(φ_i)ᵀ skew(φ_j)
    P = np.einsum("k,kiba,kjbc->iajc", mk, Ps, Ps).reshape(3 * m, 3 * m)
    # Ψ̃ᵀMΦ block (j, k) = Σ m skew(φ_j)ᵀ φ_k
    G = np.einsum("n,njba,nbk->jak", mk, Ps, ph).reshape(3 * m, m)
    Xt = np.einsum("n,nba,njbc->jac", mk, Xs, Ps)             # x̃ᵀMψ̃_j  (m, 3, 3)
    I1 = Xt + Xt.transpose(0, 2, 1)
    phit_psit = np.einsum("n,njac->ajc", mk, Ps).reshape(3, 3 * m)
    return {
        "mass": np.array(mass), "first_moment": S, "centre_of_mass": S / mass, "inertia": inertia,
        "translational_coupling": Ct, "rotational_coupling": Cr, "inertia_first_order": I1,
        "psi_tilde_m_psi": G, "psi_tilde_m_psi_tilde": P, "phit_m_psi_tilde": phit_psit,
        "xref_tilde_m_psi_tilde": Xt.transpose(1, 0, 2).reshape(3, 3 * m),
        "nodal_mass_matrix": mass * np.eye(3), "nodal_first_moment": S, "nodal_inertia": inertia,
    }


def lattice_modal_data(lat: Lattice, interfaces: dict, n_modes: int, *, frame: str = "buckens",
                       frame_interface: str | None = None, rayleigh=(0.0, 0.0), geometric_stiffness: bool = False,
                       title: str = "lattice body") -> ModalData:
    """Modal data of a lattice: interfaces {name: node indices}; the first n_modes elastic modes (mass-normalised)
    of the free body (frame "buckens") or with the nodes of ``frame_interface`` held (frame "clamped");
    rayleigh = (alpha 1/s, beta s): D = alpha M_r + beta K_r; geometric_stiffness: unit K_geo of the six loads of
    every interface except the clamped one (a clamped frame only; loads at the patch centroid, RBE3-like)."""
    M, K = lat.mass_matrix(), lat.stiffness_matrix()
    n = lat.n_dofs
    if frame == "clamped":
        held = np.zeros(n, dtype=bool)
        for k in interfaces[frame_interface]:
            held[3 * k:3 * k + 3] = True
        free = ~held
        w2, V = scipy.linalg.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], subset_by_index=(0, n_modes - 1))
        Phi = np.zeros((n, n_modes))
        Phi[free] = V
    elif frame == "buckens":
        w2, V = scipy.linalg.eigh(K, M, subset_by_index=(0, n_modes + 5))
        w2, Phi = w2[6:], V[:, 6:]
    else:
        raise ValueError(f"frame {frame!r}: 'buckens' or 'clamped'")
    Phi = Phi / np.sqrt(np.einsum("ij,ij->j", Phi, M @ Phi))
    Mr, Kr = Phi.T @ M @ Phi, Phi.T @ K @ Phi
    Mr, Kr = 0.5 * (Mr + Mr.T), 0.5 * (Kr + Kr.T)
    ds = {f"/invariants/{k}": np.asarray(v, dtype=float) for k, v in invariants(lat.nodes, lat.masses, Phi).items()}
    ds["/mesh/node_coordinates"] = lat.nodes
    ds["/modes/kinds"] = np.array(["eigen"] * n_modes, dtype=str)
    ds["/modes/generators"] = np.array([f"eigen {i + 1}" for i in range(n_modes)], dtype=str)
    ds["/modes/frequencies_hz"] = np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
    ds["/reduced/mass"] = Mr
    ds["/reduced/stiffness"] = Kr
    ds["/reduced/damping"] = rayleigh[0] * Mr + rayleigh[1] * Kr
    ds["/modes/shapes"] = Phi
    if lat.cells is not None and len(lat.cells):
        ds["/mesh/cells"] = lat.cells
    attrs = {"/": {"schema": SCHEMA, "title": title, "frame": frame, "frame_interface": frame_interface or "",
                   "normalisation": "mass", "dof_ordering": "node-major", "n_nodes": lat.nodes.shape[0],
                   "n_dofs": n, "n_modes": n_modes}}
    for name, patch in interfaces.items():
        patch = np.asarray(patch, dtype=int)
        motion, point = rigid_fit(lat.nodes, patch, Phi)
        ds[f"/interfaces/{name}/motion"] = motion
        ds[f"/interfaces/{name}/nodes"] = patch
        ds[f"/interfaces/{name}/weights"] = np.full(patch.size, 1.0 / patch.size)
        attrs[f"/interfaces/{name}"] = {"surface": name, "carries": "forces+moments", "point": point,
                                        "centroid": point, "area": 1.0}
    if geometric_stiffness:
        if frame != "clamped":
            raise ValueError("synthetic geometric stiffness: clamped frame only (no inertia relief here)")
        free = np.ones(n, dtype=bool)
        for k in interfaces[frame_interface]:
            free[3 * k:3 * k + 3] = False
        Kff = K[np.ix_(free, free)]
        for name, patch in interfaces.items():
            if name == frame_interface:
                continue
            B = interface_load_operator(lat.nodes, np.asarray(patch, dtype=int), n)
            for c, comp in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz")):
                u = np.zeros(n)
                u[free] = np.linalg.solve(Kff, B[free, c])
                Kg = lat.geometric_stiffness_matrix(u)
                case = f"{name}.{comp}"
                ds[f"/geometric_stiffness/{case}"] = Phi.T @ Kg @ Phi
                attrs[f"/geometric_stiffness/{case}"] = {"kind": "interface", "interface": name, "component": c,
                                                         "unit": "N" if c < 3 else "N*m"}
    data = ModalData(ds, attrs, source=title)
    validate(data, source=title)
    return data


def interface_load_operator(nodes: np.ndarray, patch: np.ndarray, n_dofs: int) -> np.ndarray:
    """B (n_dofs, 6): nodal forces of unit interface loads at the patch centroid, the dual of rigid_fit
    (Bᵀu = rigid_fit(u)): force F -> F/k per node, moment M -> (J⁻¹M) × r per node."""
    X = nodes[patch]
    c = X.mean(axis=0)
    r = X - c
    J = np.einsum("ki,ki->", r, r) * np.eye(3) - r.T @ r
    B = np.zeros((n_dofs, 6))
    k = patch.size
    for a in range(3):
        e = np.eye(3)[a]
        for i, node in enumerate(patch):
            B[3 * node:3 * node + 3, a] = e / k
            B[3 * node:3 * node + 3, 3 + a] = np.cross(np.linalg.solve(J, e), r[i])
    return B
