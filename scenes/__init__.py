"""Scene schema, the plan, studies and the `nomo` command line."""

# The public modules of this package (import them by name; nothing is imported here).
__all__ = [
    "cli", "commands", "console", "library", "plan", "scene", "simulate", "system_info",
]
