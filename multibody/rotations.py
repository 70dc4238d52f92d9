"""Rotations: skew matrices, unit quaternions (Euler parameters), rotation vectors, tangent operators.

Conventions used everywhere in multibody/:

* skew(a) b = a × b, skew(a) = [[0, −a3, a2], [a3, 0, −a1], [−a2, a1, 0]].
* A quaternion p = (p0, p1, p2, p3), scalar first, |p| = 1, gives the rotation
  matrix A(p) = (2p0² − 1) I + 2 (e eᵀ + p0 skew(e)), e = (p1, p2, p3), which
  maps body-frame components to inertial ones (x_inertial = A x_body).
* Body-frame angular velocity ω: Ȧ = A skew(ω), ṗ = ½ p ⊗ (0, ω).
* A rotation vector θ (rad) gives R(θ) = exp(skew(θ)) (Rodrigues); its
  spatial tangent T(θ) satisfies Ṙ Rᵀ = skew(T(θ) θ̇).

Every function takes arrays with any leading (batch) dimensions: (..., 3),
(..., 4), (..., 3, 3). They avoid np.cross, whose overhead dominates on the
small arrays of a multibody step.
"""
from __future__ import annotations

import math

import numpy as np


def _bilinear_tables():
    """Constant tables that turn the products of two small vectors into cross products, rotation matrices and
    quaternion products with one matmul (numpy's per-call overhead dominates on these sizes)."""
    eps = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[i, j, k], eps[i, k, j] = 1.0, -1.0
    # (a × b)_k = Σ_ij ε_kij a_i b_j  ->  outer(a, b).reshape(9) @ CROSS
    cross_t = np.einsum("kij->ijk", eps).reshape(9, 3)
    # skew(a).reshape(9) = a @ SKEW: skew(a)_ij = −ε_ijk a_k
    skew_t = -np.einsum("ijk->kij", eps).reshape(3, 9)
    # A(p).reshape(9) = outer(p, p).reshape(16) @ QMAT
    qmat = np.zeros((4, 4, 3, 3))
    for i in range(3):
        qmat[0, 0, i, i] = 1.0
        for k in range(3):
            qmat[k + 1, k + 1, i, i] = -1.0
        qmat[i + 1, i + 1, i, i] += 2.0
        for j in range(3):
            if j != i:
                qmat[i + 1, j + 1, i, j] += 1.0      # e_i e_j + e_j e_i, split between (i, j) and (j, i)
                qmat[j + 1, i + 1, i, j] += 1.0
    for i in range(3):
        for j in range(3):
            for k in range(3):
                # 2 p0 skew(e)_ij = −2 p0 ε_ijk e_k
                qmat[0, k + 1, i, j] -= eps[i, j, k]
                qmat[k + 1, 0, i, j] -= eps[i, j, k]
    # (a ⊗ b)_i = Σ_jk T_ijk a_j b_k  ->  outer(a, b).reshape(16) @ QMUL
    T = np.zeros((4, 4, 4))
    T[0, 0, 0] = 1.0
    for k in range(3):
        T[0, k + 1, k + 1] = -1.0
        T[k + 1, 0, k + 1] = 1.0
        T[k + 1, k + 1, 0] = 1.0
        for i in range(3):
            for j in range(3):
                T[k + 1, i + 1, j + 1] = eps[k, i, j]
    qmul = np.einsum("ijk->jki", T).reshape(16, 4)
    return cross_t, skew_t, qmat.reshape(16, 9), qmul


_CROSS, _SKEW, _QMAT, _QMUL = _bilinear_tables()


def skew(a: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3): the matrix of a × ."""
    a = np.asarray(a, dtype=float)
    return (a @ _SKEW).reshape(a.shape[:-1] + (3, 3))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for (..., 3) arrays of the same shape."""
    return ((a[..., :, None] * b[..., None, :]).reshape(a.shape[:-1] + (9,))) @ _CROSS


def quaternion_to_matrix(p: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices A(p) (body -> inertial)."""
    return ((p[..., :, None] * p[..., None, :]).reshape(p.shape[:-1] + (16,)) @ _QMAT).reshape(p.shape[:-1] + (3, 3))


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (..., 4) quaternions of the same shape: A(a ⊗ b) = A(a) A(b)."""
    return (a[..., :, None] * b[..., None, :]).reshape(a.shape[:-1] + (16,)) @ _QMUL


def quaternion_exp(theta: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors -> (..., 4) unit quaternions (cos |θ|/2, sin(|θ|/2) θ/|θ|)."""
    theta = np.asarray(theta, dtype=float)
    a2 = np.sum(theta * theta, axis=-1)
    out = np.empty(theta.shape[:-1] + (4,))
    if a2.max(initial=0.0) < 1e-4:
        # |θ| < 0.01 rad (a step's rotation): the series, truncation below 1e-20
        out[..., 0] = 1.0 - a2 * (1.0 / 8.0 - a2 * (1.0 / 384.0 - a2 / 46080.0))
        out[..., 1:] = (0.5 - a2 * (1.0 / 48.0 - a2 * (1.0 / 3840.0 - a2 / 645120.0)))[..., None] * theta
        return out
    a = np.sqrt(a2)
    safe = np.where(a > 1e-4, a, 1.0)
    out[..., 0] = np.cos(0.5 * a)
    out[..., 1:] = np.where(a > 1e-4, np.sin(0.5 * a) / safe, 0.5 - a2 / 48.0)[..., None] * theta
    return out


def matrix_to_quaternion(A: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix -> unit quaternion with p0 >= 0 (Shepperd's method)."""
    A = np.asarray(A, dtype=float)
    tr = np.trace(A)
    d = np.array([tr, A[0, 0], A[1, 1], A[2, 2]])
    k = int(np.argmax(d))
    p = np.empty(4)
    if k == 0:
        p[0] = 0.5 * np.sqrt(1.0 + tr)
        f = 0.25 / p[0]
        p[1], p[2], p[3] = f * (A[2, 1] - A[1, 2]), f * (A[0, 2] - A[2, 0]), f * (A[1, 0] - A[0, 1])
    else:
        i = k - 1
        j, l = (i + 1) % 3, (i + 2) % 3
        p[1 + i] = 0.5 * np.sqrt(1.0 + 2.0 * A[i, i] - tr)
        f = 0.25 / p[1 + i]
        p[0] = f * (A[l, j] - A[j, l])
        p[1 + j] = f * (A[j, i] + A[i, j])
        p[1 + l] = f * (A[l, i] + A[i, l])
    if p[0] < 0:
        p = -p
    return p / np.linalg.norm(p)


def rotation_vector_to_matrix(theta: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3): R(θ) = I + sin a/a θ̃ + (1 − cos a)/a² θ̃², a = |θ|."""
    theta = np.asarray(theta, dtype=float)
    a2 = np.sum(theta * theta, axis=-1)
    c1, c2, _ = _coefficients(a2)
    T = skew(theta)
    T2 = T @ T
    out = c1[..., None, None] * T + c2[..., None, None] * T2
    out[..., 0, 0] += 1.0
    out[..., 1, 1] += 1.0
    out[..., 2, 2] += 1.0
    return out


def rotation_and_tangent(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R(θ) and the spatial tangent T(θ) = I + (1 − cos a)/a² θ̃ + (a − sin a)/a³ θ̃² (Ṙ Rᵀ = skew(T θ̇))."""
    theta = np.asarray(theta, dtype=float)
    Th = skew(theta)
    T2 = Th @ Th
    a2 = np.sum(theta * theta, axis=-1)
    if a2.max(initial=0.0) < 1e-4:
        # |θ| < 0.01 rad (interface rotations of small deformation): the series
        # (the dropped terms, a⁶/5040 in c1, a⁶/40320 · a² in c2, a⁴/5040 · a² in c3, are below 1e-16)
        c1 = 1.0 - a2 * (1.0 / 6.0 - a2 / 120.0)
        c2 = 0.5 - a2 * (1.0 / 24.0 - a2 / 720.0)
        c3 = 1.0 / 6.0 - a2 / 120.0
    else:
        c1, c2, c3 = _coefficients(a2)
    c2 = c2[..., None, None]
    R = _EYE + c1[..., None, None] * Th + c2 * T2
    Tg = _EYE + c2 * Th + c3[..., None, None] * T2
    return R, Tg


_EYE = np.eye(3)


def _coefficients(a2: np.ndarray):
    """sin a/a, (1 − cos a)/a², (a − sin a)/a³ as functions of a² (Taylor series below a = 1e-3)."""
    a2 = np.asarray(a2, dtype=float)
    small = a2 < 1e-6
    a = np.sqrt(np.where(small, 1.0, a2))
    with np.errstate(invalid="ignore", divide="ignore"):
        c1 = np.where(small, 1.0 - a2 / 6.0 + a2 * a2 / 120.0, np.sin(a) / a)
        c2 = np.where(small, 0.5 - a2 / 24.0 + a2 * a2 / 720.0, (1.0 - np.cos(a)) / (a * a))
        c3 = np.where(small, 1.0 / 6.0 - a2 / 120.0 + a2 * a2 / 5040.0, (a - np.sin(a)) / (a * a * a))
    return c1, c2, c3


def axis_angle_quaternion(axis, angle: float) -> np.ndarray:
    """The unit quaternion of a rotation by ``angle`` (rad) about ``axis`` (any length > 0)."""
    axis = np.asarray(axis, dtype=float)
    n = np.linalg.norm(axis)
    if not n > 0:
        raise ValueError(f"axis_angle_quaternion: axis {axis.tolist()} has zero length")
    return quaternion_exp(axis / n * angle)


def frame_with_axis(axis, axis_index: int = 2) -> np.ndarray:
    """A right-handed orthonormal frame (3, 3), columns e_x, e_y, e_z, whose column ``axis_index`` is axis/|axis|."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    b = cross(helper, a)
    b /= np.linalg.norm(b)
    c = cross(a, b)
    F = np.empty((3, 3))
    # cyclic order: (axis, b, c) become (e_k, e_{k+1}, e_{k+2})
    F[:, axis_index] = a
    F[:, (axis_index + 1) % 3] = b
    F[:, (axis_index + 2) % 3] = c
    return F


def rotation_vector_of(A: np.ndarray) -> np.ndarray:
    """The rotation vector θ (rad, |θ| <= π) with exp(skew(θ)) = A (the inverse of rotation_vector_to_matrix)."""
    p = matrix_to_quaternion(A)
    if p[0] < 0:
        p = -p
    s = float(np.linalg.norm(p[1:]))
    if s < 1e-12:
        return 2.0 * p[1:]
    return 2.0 * math.atan2(s, float(p[0])) * p[1:] / s
