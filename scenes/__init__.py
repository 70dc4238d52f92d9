"""Scene schema, the plan, studies and the `nomo` command line."""
