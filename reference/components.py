"""Interface components, unit loads and supports as input data: what case and body files name.

Pure data and numpy (no PETSc, no DOLFINx), so that case, body and scene files parse and validate
where the heavy stack is absent; the operators that act on them live in reference.interfaces,
reference.supports and reference.algebra.constrained.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import InputError

__all__ = ["COMPONENTS", "LOAD_COMPONENTS", "Support", "skew"]

COMPONENTS = ("ux", "uy", "uz", "rx", "ry", "rz")
LOAD_COMPONENTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


def skew(v) -> np.ndarray:
    """skew(v) @ w == cross(v, w)."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass(frozen=True)
class Support:
    """A support of interface ``interface``: components fixed, and how.

    on: "interface" (default: ``interface`` names an interface) or "surface", "curve", "point": then
    ``interface`` names a physical group of the mesh and the support is Dirichlet on its nodes.
    """

    interface: str
    components: tuple[str, ...] = COMPONENTS
    kind: str = "interface"  # or "dirichlet"
    on: str = "interface"

    def __post_init__(self):
        if self.on not in ("interface", "surface", "curve", "point"):
            raise InputError(f"support of '{self.interface}': on = '{self.on}' must be interface, surface, curve or point")
        if self.on != "interface" and self.kind != "dirichlet":
            raise InputError(f"support of {self.on} '{self.interface}': a support on a physical {self.on} fixes the "
                             "displacements of its nodes (kind = \"dirichlet\"); a rigid-fit support needs an "
                             "interface (interface = NAME)")
        if self.kind not in ("interface", "dirichlet"):
            raise InputError(f"support of '{self.interface}': kind = '{self.kind}' must be 'interface' "
                             "(constraints on the patch's rigid fit Bᵀu) or 'dirichlet' (the whole patch)")
        allowed = COMPONENTS if self.kind == "interface" else COMPONENTS[:3]
        bad = [c for c in self.components if c not in allowed]
        if bad or not self.components:
            raise InputError(f"support of '{self.interface}': components {list(self.components)} — each must be one "
                             f"of {', '.join(allowed)}" + (" (a Dirichlet support fixes displacements only)"
                                                             if self.kind == "dirichlet" else ""))

    @property
    def indices(self) -> list[int]:
        """Positions of ``components`` in COMPONENTS (ux … rz: 0 … 5)."""
        return [COMPONENTS.index(c) for c in self.components]
