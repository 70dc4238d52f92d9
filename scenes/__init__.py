"""Scene files and their validation, the effects table, the plan, simulate, run_scene (the whole pipeline) and studies."""

# The public modules of this package (import them by name; nothing is imported here).
__all__ = [
    "effects", "library", "plan", "run", "scene", "simulate", "study",
]
