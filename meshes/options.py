"""Meshing options shared by every builder."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from core.errors import InputError


@dataclass(frozen=True)
class MeshOptions:
    """How a builder meshes its geometry.

    size:        characteristic element size in m (None: the builder's default)
    order:       geometry order of the elements, 1 or 2
    hex:         structured hexahedra (extrusion with layers) instead of tetrahedra
    layers:      element layers through extruded thicknesses (hexahedral meshes)
    refine:      size factor (< 1 refines) applied near interface patches
    """

    size: float | None = None
    order: int = 2
    hex: bool = False
    layers: int = 2
    refine: float = 0.5

    def __post_init__(self):
        # Types first: a TOML file can give any value (size = "coarse", hex = "yes"), the comparisons below
        # would raise TypeError or read a string as true.
        def is_number(v):
            return isinstance(v, (int, float)) and not isinstance(v, bool)

        if self.size is not None and not (is_number(self.size) and math.isfinite(self.size) and self.size > 0):
            raise InputError(f"mesh option `size` = {self.size!r}: must be a finite positive length in m "
                             "(e.g. size = 0.02 in [mesh], --size 0.02)")
        if not isinstance(self.hex, bool):
            raise InputError(f"mesh option `hex` = {self.hex!r}: must be true or false (hex = true in [mesh], "
                             "--hex / --tet)")
        if isinstance(self.order, bool) or self.order not in (1, 2):
            raise InputError(f"mesh option `order` = {self.order!r}: must be 1 or 2 (geometry order of the elements)")
        if not is_number(self.layers) or int(self.layers) != self.layers or self.layers < 1:
            raise InputError(f"mesh option `layers` = {self.layers!r}: must be a whole number >= 1")
        if not is_number(self.refine) or not (0 < self.refine <= 1):
            raise InputError(f"mesh option `refine` = {self.refine!r}: must lie in (0, 1] (1 = no local refinement)")

    def with_(self, **changes) -> "MeshOptions":
        """A copy with the given fields changed (validated again)."""
        return replace(self, **changes)

    def size_or(self, default: float) -> float:
        """The element size in m: ``size``, or ``default`` when it is None."""
        return default if self.size is None else self.size
