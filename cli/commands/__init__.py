"""One module per `nomo` sub-command; each has register(subparsers) and run(args)."""

# The public modules of this package (import them by name; nothing is imported here).
__all__ = [
    "common", "demo_cmd", "info_cmd", "mesh_cmd", "modes_cmd", "plan_cmd", "reduce_cmd", "reference_cmd",
    "simulate_cmd", "study_cmd",
]
