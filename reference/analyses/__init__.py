"""Nodal analyses, one module each (transient: a package); every ``run(model, progress) -> AnalysisResult``.

``runner`` maps the case file's ``[analysis] type`` to the module's run function; ``check_options``
checks the type's [analysis] options before any meshing or assembly (each module's own parser).
"""
from __future__ import annotations

import importlib

_MODULES = {
    "linear_static": "reference.analyses.linear_static",
    "prestressed": "reference.analyses.prestressed",
    "buckling": "reference.analyses.buckling",
    "nonlinear_static": "reference.analyses.nonlinear_static",
    "transient": "reference.analyses.transient.analysis",
}


def runner(analysis: str):
    """The run function of the analysis module for a case file's ``[analysis] type``."""
    return importlib.import_module(_MODULES[analysis]).run


# The option parser of each analysis that takes options (linear_static takes none: reference.case rejects any).
_OPTION_CHECKS = {
    "prestressed": ("reference.analyses.prestressed", lambda f, case: f(case), "check_options"),
    "buckling": ("reference.analyses.buckling", lambda f, case: f(case), "check_options"),
    "nonlinear_static": ("reference.analyses.nonlinear_static", lambda f, case: f(case.options, case.source),
                         "parse_options"),
    "transient": ("reference.analyses.transient.options", lambda f, case: f(case.options, case.source),
                  "parse_options"),
}


def check_options(case) -> None:
    """Check the case's [analysis] options with its analysis's own parser, before any work on the model.

    An unknown key or a bad value is an InputError naming the key, the value and the fix; the analysis
    parses the same options again when it runs.
    """
    entry = _OPTION_CHECKS.get(case.analysis)
    if entry is not None:
        module, call, name = entry
        call(getattr(importlib.import_module(module), name), case)


__all__ = ["check_options", "runner"]
