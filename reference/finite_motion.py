"""The finite rigid motion of an interface patch, for large rotations.

The linear fit Bᵀu of :mod:`reference.interfaces` is the small-rotation
limit of the least-squares rigid motion of a patch. For a deformed patch
x = X + u(X) the finite fit is the rigid motion X ↦ c + ū + R (X − c) that
minimises ∫ |c + ū + R r − x|² dA over the patch, r = X − c measured from
the reference centroid c (Kabsch / orthogonal Procrustes, with the area
integral instead of node weights so that it linearises exactly to Bᵀu):

    ū = (1/A) ∫ u dA                       patch mean displacement, m
    H = ∫ (r + u) rᵀ dA = I_r + ∫ u rᵀ dA  (m⁴), I_r = ∫ r rᵀ dA = ½ tr(J) I − J
    R = polar factor of H                   (H = R S, S symmetric; det R = +1)

ū and H are linear in u: each entry is a dot product with a fixed Vec (the
12 Vecs of :class:`PatchFit`), so the fit is the same on any number of
ranks. For small u, R ≈ I + skew(θ) with J θ = ∫ r × u dA, which is Bᵀu.
A flat patch has rank-2 I_r; the proper polar factor is still unique.

The derivative of R (needed for the tangent of follower loads): with
dR = R skew(ω) (ω in the body frame),

    (tr(S) I − S) ω = axial(Rᵀ dH − dHᵀ R),

so ω is linear in du through the same Vecs: ω_k = W_k · du
(:meth:`PatchFit.rotation_rows`).
"""
from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import numpy as np
import ufl
from petsc4py import PETSc

from reference import dolfinx_compat as dfx
from reference.components import skew
from reference.elasticity import ElasticBody
from reference.interfaces import Interface


# ---------------------------------------------------------------- rotations (pure numpy)
def polar_rotation(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, S) with H = R S, R a proper rotation (det +1), S = RᵀH symmetric (3×3 each)."""
    U, _, Vt = np.linalg.svd(np.asarray(H, dtype=float))
    d = np.sign(np.linalg.det(U @ Vt)) or 1.0
    R = U @ np.diag([1.0, 1.0, d]) @ Vt
    S = R.T @ H
    return R, 0.5 * (S + S.T)


def rotation_matrix(rotvec) -> np.ndarray:
    """exp(skew(φ)): the rotation by |φ| rad about φ/|φ| (Rodrigues)."""
    phi = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(phi))
    K = skew(phi)
    if angle < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(angle) / angle * K + (1.0 - np.cos(angle)) / angle**2 * K @ K


def rotation_vector(R: np.ndarray, previous=None) -> np.ndarray:
    """Rotation vector φ (rad) with exp(skew(φ)) = R.

    Without ``previous``: the principal value, |φ| ≤ π. With ``previous``
    (the rotation vector of the step before), the branch φ + 2πk φ/|φ|
    nearest to it, so that a history through |φ| = π and beyond (an end
    rolled up into a circle turns by 2π) stays continuous.
    """
    R = np.asarray(R, dtype=float)
    # Quaternion from R by Shepperd's method: stable for every angle, including π.
    tr = np.trace(R)
    m = np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]])
    if m == 0:
        w = 0.5 * np.sqrt(max(1.0 + tr, 0.0))
        v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4.0 * w)
    else:
        i = m - 1
        j, k = (i + 1) % 3, (i + 2) % 3
        v = np.zeros(3)
        v[i] = 0.5 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 0.0))
        w = (R[k, j] - R[j, k]) / (4.0 * v[i])
        v[j] = (R[j, i] + R[i, j]) / (4.0 * v[i])
        v[k] = (R[k, i] + R[i, k]) / (4.0 * v[i])
    if w < 0.0:
        w, v = -w, -v
    s = float(np.linalg.norm(v))
    angle = 2.0 * np.arctan2(s, w)                      # in [0, π]
    if previous is None:
        return v * (angle / s) if s > 1e-15 else 2.0 * v
    p = np.asarray(previous, dtype=float)
    if s <= 1e-12:
        # R ≈ I: the candidates are 2πk along any axis; follow the previous axis.
        pn = float(np.linalg.norm(p))
        k = round(pn / (2.0 * np.pi))
        return 2.0 * v + (2.0 * np.pi * k * p / pn if k else 0.0)
    axis = v / s
    k = round((float(axis @ p) - angle) / (2.0 * np.pi))
    return axis * (angle + 2.0 * np.pi * k)


def rotation_derivative(R: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Q (3, 3, 3): ω_k = Σ_ab Q[k, a, b] dH[a, b] for dR = R skew(ω) of the polar factor of H = R S."""
    A = np.trace(S) * np.eye(3) - S
    Ainv = np.linalg.inv(A)
    Q = np.empty((3, 3, 3))
    for a in range(3):
        for b in range(3):
            E = np.zeros((3, 3))
            E[a, b] = 1.0
            X = R.T @ E - E.T @ R
            Q[:, a, b] = Ainv @ np.array([X[2, 1], X[0, 2], X[1, 0]])
    return Q


# ---------------------------------------------------------------- nodal vectors
def rotate_nodal(vec: PETSc.Vec, R: np.ndarray, out: PETSc.Vec | None = None) -> PETSc.Vec:
    """Each node's 3-vector of ``vec`` rotated by R (owned entries; blocks of 3 in DOF order)."""
    out = vec.duplicate() if out is None else out
    a = vec.getArray(readonly=True).reshape(-1, 3)
    out.setArray((a @ np.asarray(R).T).ravel())
    return out


def cross_nodal(vec: PETSc.Vec, e: np.ndarray, R: np.ndarray, out: PETSc.Vec | None = None) -> PETSc.Vec:
    """Node blocks R (e × b_i) of ``vec`` = b: the change of R b under dR = R skew(e)."""
    out = vec.duplicate() if out is None else out
    a = vec.getArray(readonly=True).reshape(-1, 3)
    out.setArray((np.cross(np.asarray(e, dtype=float), a) @ np.asarray(R).T).ravel())
    return out


# ---------------------------------------------------------------- the patch fit
@dataclass(frozen=True)
class RigidFit:
    """The finite rigid fit of a patch.

    R:            (3, 3) rotation
    S:            (3, 3) symmetric stretch of H = R S (m⁴)
    rotvec:       (3,) rotation vector of R, rad
    mean:         (3,) ū, mean displacement of the patch (= translation of the centroid), m
    translation:  (3,) translation of the interface's reference point p: ū + (R − I)(p − c), m
    """

    R: np.ndarray
    S: np.ndarray
    rotvec: np.ndarray
    mean: np.ndarray
    translation: np.ndarray

    @property
    def motion6(self) -> np.ndarray:
        """(ux, uy, uz, rx, ry, rz): translation of the reference point and rotation vector."""
        return np.concatenate([self.translation, self.rotvec])


class PatchFit:
    """Finite rigid fit of one interface patch; build once per interface, call :meth:`fit` per state."""

    def __init__(self, eb: ElasticBody, iface: Interface):
        self.interface = iface
        mesh = eb.mesh
        tag = eb.body.surface_tag(iface.surface)
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=eb.body.facet_tags)(tag)
        v = ufl.TestFunction(eb.V)
        r = ufl.SpatialCoordinate(mesh) - dolfinx.fem.Constant(mesh, np.asarray(iface.centroid, dtype=dfx.SCALAR))
        a = dolfinx.fem.Constant(mesh, np.zeros(3, dtype=dfx.SCALAR))
        b = dolfinx.fem.Constant(mesh, np.zeros(3, dtype=dfx.SCALAR))
        mean_form = dfx.form(ufl.inner(a, v) * ds)
        moment_form = dfx.form(ufl.dot(b, r) * ufl.inner(a, v) * ds)
        eye = np.eye(3)
        self.mean_vecs = []                         # m_i · u = ū_i
        for i in range(3):
            a.value[:] = eye[i] / iface.area
            self.mean_vecs.append(dfx.assemble_vector(mean_form))
        self.moment_vecs = [[None] * 3 for _ in range(3)]   # G_ij · u = ∫ u_i r_j dA
        for i in range(3):
            a.value[:] = eye[i]
            for j in range(3):
                b.value[:] = eye[j]
                self.moment_vecs[i][j] = dfx.assemble_vector(moment_form)
        self.Ir = 0.5 * np.trace(iface.J) * np.eye(3) - iface.J
        # ∫ r dA is zero up to round-off of r = X − c (|c| ≫ |r| on a small patch far from the
        # origin); subtracting ū ⊗ ∫ r dA keeps a large translation out of H (1.5e-11 → round-off in R).
        comm = mesh.comm
        self._first_moment = np.array([comm.allreduce(dolfinx.fem.assemble_scalar(dfx.form(r[j] * ds)))
                                       for j in range(3)])
        self._offset = np.asarray(iface.point, dtype=float) - np.asarray(iface.centroid, dtype=float)

    def H(self, u: PETSc.Vec, mean=None) -> np.ndarray:
        """H = I_r + ∫ (u − ū) rᵀ dA (3×3, m⁴); ∫ ū rᵀ dA = 0 exactly, and numerically removed."""
        mean = np.array([m.dot(u) for m in self.mean_vecs]) if mean is None else mean
        G = np.array([[self.moment_vecs[i][j].dot(u) for j in range(3)] for i in range(3)])
        return self.Ir + G - np.outer(mean, self._first_moment)

    def fit(self, u: PETSc.Vec, previous_rotvec=None) -> RigidFit:
        """The rigid fit for displacement u; ``previous_rotvec`` picks the continuous branch of rotvec."""
        mean = np.array([m.dot(u) for m in self.mean_vecs])
        R, S = polar_rotation(self.H(u, mean))
        rotvec = rotation_vector(R, previous_rotvec)
        return RigidFit(R, S, rotvec, mean, mean + (R - np.eye(3)) @ self._offset)

    def rotation_rows(self, fit: RigidFit) -> list[PETSc.Vec]:
        """Three Vecs W_k with ω_k = W_k · du, dR = R skew(ω): the derivative of the fitted rotation."""
        Q = rotation_derivative(fit.R, fit.S)
        rows = []
        for k in range(3):
            w = self.mean_vecs[0].duplicate()
            w.zeroEntries()
            for i in range(3):
                for j in range(3):
                    w.axpy(float(Q[k, i, j]), self.moment_vecs[i][j])
            rows.append(w)
        return rows


class InterfaceFits:
    """Finite rigid fits of several interfaces, tracking each rotation vector's branch from state to state.

    Call it with the displacement of each successive state (load or time steps): it returns
    {name: (ux, uy, uz, rx, ry, rz)}, each rotation vector continuous with the previous call's.
    """

    def __init__(self, eb: ElasticBody, interfaces: dict[str, Interface]):
        self.fits = {name: PatchFit(eb, iface) for name, iface in interfaces.items()}
        self.previous = {name: np.zeros(3) for name in self.fits}

    def __call__(self, u: PETSc.Vec) -> dict[str, np.ndarray]:
        """The motion of every interface for displacement ``u`` (translation m, rotation vector rad)."""
        out = {}
        for name, fit_obj in self.fits.items():
            fit = fit_obj.fit(u, self.previous[name])
            self.previous[name] = fit.rotvec
            out[name] = fit.motion6
        return out
