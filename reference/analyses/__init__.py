"""Nodal analyses, one module each (transient: a package); every ``run(model, progress) -> AnalysisResult``.

REGISTRY maps the case file's ``[analysis] type`` to the module's run function.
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


__all__ = ["runner"]
