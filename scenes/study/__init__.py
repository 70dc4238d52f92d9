"""Studies: what accuracy costs in time — nodal and modal variants side by side against one reference.

Modules (import them by name; nothing is imported here):

* ``schema``  study files: parsing and validation (no PETSc, no DOLFINx)
* ``run``     run_study: the reference and each variant once, results kept per variant (reruns skip them)
* ``report``  errors against the reference, costs, the table, the Pareto plot, summary.json

`nomo study STUDY.toml -o DIR` runs one (cli/commands/study_cmd.py); docs/studies.md.
"""

__all__ = ["report", "run", "schema"]
