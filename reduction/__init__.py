"""Modal reduction on PETSc objects and numpy: eigenmodes, frequency-response, static modes, selection, invariants."""

# The public modules of this package (import them by name; nothing is imported here).
__all__ = [
    "augment", "block_solve", "body_file", "damping", "deselection", "eigen", "eigenmodes", "exudyn_export",
    "frm", "invariants", "modal_analysis", "modal_data", "modal_derivatives", "modeset", "orthogonalise",
    "quality", "recipe_f", "reduce_body", "reduced_svk", "rigid_modes", "selection", "static_modes",
    "unit_loads",
]
