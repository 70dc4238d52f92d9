"""Validity monitor: warns when modal amplitudes or loads leave the range where the chosen effects hold.

Checked every ``every`` accepted steps for each flexible body:

* interface translation |U q| larger than ``displacement_fraction`` of the
  body size, or interface rotation |Θ q| larger than ``rotation_limit`` (rad):
  the deformation field is first order in q (no quadratic deformation terms,
  the paper's model C), so shortening and the coupling of bending and
  torsion at such amplitudes are missing;
* when the body's file has unit geometric stiffness matrices: the reduced
  buckling factor μ of the current loads (K + μ K_geo(L) singular, L from
  the joint reactions, marker loads and inertia loads) below
  ``buckling_margin`` — the loads are then above 1/margin of the buckling
  load; with geometric stiffening off the stiffness loss is not simulated.

Each kind of warning is issued once per body (warnings.warn, category
ValidityWarning) and every finding is kept in ``findings`` (t, body, kind,
value, limit).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np


class ValidityWarning(UserWarning):
    """A simulation left the range where its modelling assumptions hold."""


@dataclass
class ValidityMonitor:
    """Limits of the validity checks and what they found (see the module docstring).

    findings: [(t, body, kind, value, limit)]; maxima: {body: {"displacement", "rotation", "load_factor"}}.
    """

    every: int = 10
    displacement_fraction: float = 0.05
    rotation_limit: float = 0.1
    buckling_margin: float = 2.0
    findings: list = field(default_factory=list)
    maxima: dict = field(default_factory=dict)
    _warned: set = field(default_factory=set)

    def check(self, state, system) -> None:
        """Check every flexible body at ``state``: update the maxima, record findings and warn once per kind.

        The caller decides when to check (the integrator: every ``every`` accepted steps).
        """
        loads = None
        for b in system.bodies:
            if not b.flexible:
                continue
            q = state.body(b).q
            disp = rot = 0.0
            for name, d in b.markers.items():
                if d.interface is None:
                    continue
                u = d.motion @ q
                disp = max(disp, float(np.linalg.norm(u[0:3])))
                rot = max(rot, float(np.linalg.norm(u[3:6])))
            mx = self.maxima.setdefault(b.name, {"displacement": 0.0, "rotation": 0.0, "load_factor": 0.0})
            mx["displacement"] = max(mx["displacement"], disp)
            mx["rotation"] = max(mx["rotation"], rot)
            if disp > self.displacement_fraction * b.size:
                self._find(state.t, b, "displacement", disp, self.displacement_fraction * b.size,
                           f"body '{b.name}': interface displacement {disp:.3g} m exceeds "
                           f"{self.displacement_fraction:g} of the body size {b.size:.3g} m at t = {state.t:.4g} s; "
                           "the first-order (linear) deformation field is not valid there (quadratic "
                           "deformation terms are off)")
            if rot > self.rotation_limit:
                self._find(state.t, b, "rotation", rot, self.rotation_limit,
                           f"body '{b.name}': interface rotation {rot:.3g} rad exceeds {self.rotation_limit:g} rad "
                           f"at t = {state.t:.4g} s; the linear rotation field of the modes is not valid there")
            gsd = b.geometric_stiffness_data
            if gsd is not None:
                if loads is None:
                    system.joint_reactions(state)           # fills the reaction coefficients of this state
                    loads = system.interface_loads(state)
                a0, al, om = system.inertia_loads(b, state)
                L = gsd.loads(loads.get(b.name, {}), a0, al, om)
                mu = gsd.buckling_factor(b.inertia.modal_stiffness, L)
                mx["load_factor"] = max(mx["load_factor"], 1.0 / mu if mu > 0 else np.inf)
                if mu < self.buckling_margin:
                    on = "on" if b.geometric_stiffening is not None else "off"
                    self._find(state.t, b, "buckling", 1.0 / mu, 1.0 / self.buckling_margin,
                               f"body '{b.name}': the loads at t = {state.t:.4g} s are {1.0 / mu:.3g} of the reduced "
                               f"buckling load (limit {1.0 / self.buckling_margin:.3g}); geometric stiffening is {on}")

    def _find(self, t, body, kind, value, limit, message) -> None:
        self.findings.append((float(t), body.name, kind, float(value), float(limit)))
        if (body.name, kind) not in self._warned:
            self._warned.add((body.name, kind))
            warnings.warn(message, ValidityWarning, stacklevel=4)
