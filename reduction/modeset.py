"""A mode set: a frozen value holding shape vectors and what they are.

Operations on mode sets (orthogonalise, deselect, select, ...) take a
ModeSet and return a new one; nothing mutates a set in place.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from petsc4py import PETSc

from core.errors import InputError

KINDS = ("rigid", "eigen", "frm", "static", "inertia_relief", "modal_derivative")


@dataclass(frozen=True)
class Dropped:
    """A vector an operation removed from a set, and why (orthogonalise, deselect, select).

    value: the measured quantity the decision was made on (a norm ratio, a frequency in Hz,
    a contribution or participation factor); the reason says which, with the threshold.
    """

    generator: str
    kind: str
    reason: str
    value: float = float("nan")


@dataclass(frozen=True)
class ModeSet:
    """m shape vectors of one body, distributed like its stiffness matrix.

    vectors:        m PETSc Vecs (N DOFs each, this rank's rows)
    kinds:          m entries of KINDS
    frequencies_hz: (m,) ω/2π of eigenmodes; ω̄/2π of other vectors once re-diagonalised; nan before
    generators:     m strings saying where each vector came from ("eigen 3", "frm p20.Fz at 10 Hz")
    normalisation:  "mass" (φᵀMφ = 1) or "none"
    provenance:     solver options, shifts, tolerances, ...
    """

    vectors: tuple = field(repr=False)
    kinds: tuple[str, ...]
    frequencies_hz: np.ndarray
    generators: tuple[str, ...]
    normalisation: str = "none"
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        m = len(self.vectors)
        if not (len(self.kinds) == len(self.generators) == len(self.frequencies_hz) == m):
            raise ValueError(f"ModeSet: {m} vectors but {len(self.kinds)} kinds, {len(self.generators)} generators, "
                             f"{len(self.frequencies_hz)} frequencies")
        for k in self.kinds:
            if k not in KINDS:
                raise ValueError(f"ModeSet: unknown kind '{k}' (kinds: {', '.join(KINDS)})")
        object.__setattr__(self, "vectors", tuple(self.vectors))
        object.__setattr__(self, "kinds", tuple(self.kinds))
        object.__setattr__(self, "generators", tuple(self.generators))
        object.__setattr__(self, "frequencies_hz", np.asarray(self.frequencies_hz, dtype=float))

    def __len__(self) -> int:
        return len(self.vectors)

    @property
    def n_modes(self) -> int:
        """Number m of vectors."""
        return len(self.vectors)

    def subset(self, indices) -> "ModeSet":
        """The vectors at ``indices`` (in that order) with their kinds, frequencies and generators."""
        idx = [int(i) for i in indices]
        for i in idx:
            if not 0 <= i < len(self):
                raise InputError(f"mode index {i} out of range (the set has {len(self)} modes)")
        return replace(self, vectors=tuple(self.vectors[i] for i in idx), kinds=tuple(self.kinds[i] for i in idx),
                       frequencies_hz=self.frequencies_hz[idx], generators=tuple(self.generators[i] for i in idx))

    def of_kind(self, *kinds: str) -> "ModeSet":
        """The vectors whose kind is one of ``kinds``, in order."""
        return self.subset([i for i, k in enumerate(self.kinds) if k in kinds])

    def concat(self, other: "ModeSet") -> "ModeSet":
        """This set followed by ``other``; normalisation kept if both agree (else "none"), provenance merged."""
        norm = self.normalisation if self.normalisation == other.normalisation else "none"
        return ModeSet(self.vectors + other.vectors, self.kinds + other.kinds,
                       np.concatenate([self.frequencies_hz, other.frequencies_hz]),
                       self.generators + other.generators, norm, {**self.provenance, **other.provenance})

    def local_array(self) -> np.ndarray:
        """(n_local, m) copy of this rank's rows."""
        if not self.vectors:
            return np.zeros((0, 0))
        return np.column_stack([v.getArray(readonly=True) for v in self.vectors])

    def project(self, A: PETSc.Mat) -> np.ndarray:
        """ΦᵀAΦ (m × m, the same on every rank).

        An AIJ matrix is multiplied with Φ as one dense block (the matrix is read once for all
        columns: 9.9 ms a column against 32 ms a product with one Vec, 30k-DOF panel) and ΦᵀAΦ
        summed over ranks once; other types column by column.
        """
        m = len(self)
        if m == 0:
            return np.zeros((0, 0))
        if A.getType() in ("seqaij", "mpiaij"):
            from reference.algebra.block_lanczos import dense_matrix

            phi = self.local_array()
            D = dense_matrix(A.getComm(), phi, A.getSize()[1])
            P = A.matMult(D)
            local = phi.T @ P.getDenseArray()
            D.destroy()
            P.destroy()
            return A.getComm().tompi4py().allreduce(local)
        y = A.createVecLeft()
        out = np.empty((m, m))
        for j, vj in enumerate(self.vectors):
            A.mult(vj, y)
            for i, vi in enumerate(self.vectors):
                out[i, j] = vi.dot(y)
        return out

    def dot(self, vec: PETSc.Vec) -> np.ndarray:
        """Φᵀv (m,)."""
        return np.array([v.dot(vec) for v in self.vectors])

    def combine(self, coefficients) -> PETSc.Vec:
        """Φ c as a Vec."""
        c = np.asarray(coefficients, dtype=float)
        out = self.vectors[0].duplicate()
        out.zeroEntries()
        out.maxpy(c.tolist(), list(self.vectors))
        return out
