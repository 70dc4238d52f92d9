"""Everything DOLFINx: meshes into DOLFINx, materials, forms, assembly, nodal reference solutions.

Only :mod:`reference.dolfinx_compat` branches on the DOLFINx version. :mod:`reference.algebra` is the
exception to "everything DOLFINx": the PETSc/SLEPc algebra (direct and constrained solves, Newton, the
time schemes, the eigensolver) without DOLFINx, which reduction uses directly.
"""

# The public modules of this package (import them by name; nothing is imported here).
__all__ = [
    "algebra", "analyses", "body_mesh", "case", "components", "dolfinx_compat", "elasticity", "finite_motion",
    "geometric_stiffness", "hyperelastic", "inertia_forms", "interfaces", "materials", "model",
    "patch_nodes", "prescribed_motion", "quadrature_gradients", "results", "stress_modes", "supports",
    "svk_expansion", "time_functions", "unit_geometric_stiffness",
]
