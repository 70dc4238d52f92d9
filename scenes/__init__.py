"""Scene files and their validation, the plan, and simulate (scene → system → results)."""

# The public modules of this package (import them by name; nothing is imported here).
__all__ = [
    "library", "plan", "scene", "simulate",
]
