"""The materials library and explicit material specifications.

A material is isotropic linear elastic (E in Pa, nu, rho in kg/m^3). Physical
volumes of nomo's meshes are named after a library material, so a mesh
carries its default materials; ``--material`` overrides them.

The CFRP entry is a quasi-isotropic laminate's in-plane equivalent; the
panel entry is the equivalent solid of a solar-panel sandwich
(CFRP face sheets on aluminium honeycomb, 25 mm thick, about 3 kg/m^2 with
cells): E_eq = 5 GPa and rho_eq = 120 kg/m^3 (120 kg/m^3 x 0.025 m = 3 kg/m^2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from core.errors import InputError


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material: E (Pa), nu, rho (kg/m³), checked when made.

    E and rho must be positive and nu in (−1, 0.5) (a stable isotropic solid); InputError otherwise.
    """

    name: str
    E: float      # Young's modulus, Pa
    nu: float     # Poisson's ratio
    rho: float    # density, kg/m^3

    def __post_init__(self):
        for key, value in (("E", self.E), ("nu", self.nu), ("rho", self.rho)):
            if not isinstance(value, (int, float)) or math.isnan(value) or math.isinf(value):
                raise InputError(f"material '{self.name}': {key} = {value!r} is not a finite number")
        if self.E <= 0:
            raise InputError(f"material '{self.name}': E = {self.E!r} Pa must be positive (e.g. E=210e9)")
        if self.rho <= 0:
            raise InputError(f"material '{self.name}': rho = {self.rho!r} kg/m^3 must be positive (e.g. rho=7850)")
        if not (-1.0 < self.nu < 0.5):
            raise InputError(f"material '{self.name}': nu = {self.nu!r} must lie in (-1, 0.5) for a stable isotropic solid")

    @property
    def lame(self) -> tuple[float, float]:
        """(lambda, mu) in Pa."""
        mu = self.E / (2 * (1 + self.nu))
        lam = self.E * self.nu / ((1 + self.nu) * (1 - 2 * self.nu))
        return lam, mu


LIBRARY: dict[str, Material] = {
    m.name: m
    for m in (
        Material("steel", 210e9, 0.3, 7850.0),
        Material("aluminium", 70e9, 0.33, 2700.0),
        Material("titanium", 114e9, 0.34, 4430.0),
        Material("cfrp_qi", 55e9, 0.30, 1550.0),
        Material("panel_sandwich", 5e9, 0.30, 120.0),
    )
}


def material(spec: str | Material) -> Material:
    """A library name (``steel``) or explicit values (``E=210e9,nu=0,rho=7850``)."""
    if isinstance(spec, Material):
        return spec
    text = str(spec).strip()
    if "=" not in text:
        try:
            return LIBRARY[text]
        except KeyError:
            raise InputError(
                f"material '{text}' is not in the library ({', '.join(LIBRARY)}); "
                "give a library name or explicit values like E=210e9,nu=0.3,rho=7850"
            ) from None
    values: dict[str, float] = {}
    base: Material | None = None
    for part in text.split(","):
        key, sep, val = part.partition("=")
        key = key.strip()
        if not sep:
            if key in LIBRARY and base is None:
                base = LIBRARY[key]
                continue
            raise InputError(f"material '{text}': '{part}' is not key=value (keys: E, nu, rho)")
        if key not in ("E", "nu", "rho"):
            raise InputError(f"material '{text}': unknown key '{key}' (keys: E, nu, rho)")
        try:
            values[key] = float(val)
        except ValueError:
            raise InputError(f"material '{text}': {key} = '{val}' is not a number") from None
    if base is not None:
        merged = {"E": base.E, "nu": base.nu, "rho": base.rho, **values}
        return Material(base.name + "*", **merged)
    missing = {"E", "nu", "rho"} - set(values)
    if missing:
        raise InputError(f"material '{text}': missing {', '.join(sorted(missing))} (give E, nu and rho)")
    return Material(text, **values)
