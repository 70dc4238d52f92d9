"""Everything DOLFINx: meshes into DOLFINx, materials, forms, assembly, nodal reference solutions.

Only :mod:`reference.dolfinx_compat` branches on the DOLFINx version.
"""

# The public modules of this package (import them by name; nothing is imported here).
__all__ = [
    "analyses", "body_mesh", "case", "constraints", "dolfinx_compat", "elasticity", "finite_motion",
    "geometric_stiffness", "hyperelastic", "inertia_forms", "interfaces", "linear_solver",
    "materials", "model", "newton", "patch_nodes", "prescribed_motion", "quadrature_gradients", "results",
    "stress_modes", "supports", "svk_expansion", "time_functions", "time_integration",
    "unit_geometric_stiffness",
]
