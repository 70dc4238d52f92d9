"""Light floating-frame multibody integrator (reads modal data files; never imports DOLFINx)."""
