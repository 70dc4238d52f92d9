"""The six rigid-body modes of a 3D body, built analytically from node coordinates.

Translation i: the unit vector e_i at every node. Rotation i: e_i x (x - c)
about a point c (the centre of mass for a mean-axis frame). They span the
null space of the free body's stiffness matrix.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from reference.algebra.block_lanczos import mat_times_block


def rigid_mode_arrays(coords: np.ndarray, centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(6, 3n) array: three translations, then rotations about x, y, z through ``centre``.

    coords: (n, 3) node coordinates in m, node-major DOF ordering (x, y, z per node).
    """
    x = np.asarray(coords, dtype=float) - np.asarray(centre, dtype=float)
    n = x.shape[0]
    modes = np.zeros((6, n, 3))
    for i in range(3):
        modes[i, :, i] = 1.0
    # e_x × r = (0, -z, y); e_y × r = (z, 0, -x); e_z × r = (-y, x, 0)
    modes[3, :, 1], modes[3, :, 2] = -x[:, 2], x[:, 1]
    modes[4, :, 0], modes[4, :, 2] = x[:, 2], -x[:, 0]
    modes[5, :, 0], modes[5, :, 1] = -x[:, 1], x[:, 0]
    return modes.reshape(6, 3 * n)


def rigid_mode_vecs(template: PETSc.Vec, owned_coords: np.ndarray, centre=(0.0, 0.0, 0.0)) -> list[PETSc.Vec]:
    """Rigid modes as PETSc Vecs with the layout of ``template`` (owned block rows only)."""
    arrays = rigid_mode_arrays(owned_coords, centre)
    vecs = []
    for row in arrays:
        v = template.duplicate()
        v.setArray(row) if v.getLocalSize() == row.size else _size_error(v, row)
        vecs.append(v)
    return vecs


def _size_error(v, row):
    raise ValueError(f"rigid modes: vector has {v.getLocalSize()} local entries but coordinates give {row.size}")


def null_space_residuals(K: PETSc.Mat, vecs: list[PETSc.Vec]) -> np.ndarray:
    """||K r|| / (||K||_inf ||r||) for each vector: ~1e-14 for a true rigid mode.

    K is multiplied with all vectors as one block (one pass over K; reference.algebra.block_lanczos).
    """
    if not vecs:
        return np.zeros(0)
    norm_k = K.norm(PETSc.NormType.INFINITY)
    X = np.column_stack([r.getArray(readonly=True) for r in vecs])
    KX = mat_times_block(K, X)
    sq = K.getComm().tompi4py().allreduce(np.stack([np.einsum("ij,ij->j", KX, KX), np.einsum("ij,ij->j", X, X)]))
    return np.sqrt(sq[0]) / (norm_k * np.sqrt(sq[1]))
