"""Modal reduction on PETSc objects and numpy: eigenmodes, frequency-response, static modes, selection, invariants."""
