"""Parametric gmsh geometry of flexible bodies.

Every builder is a function ``build_<name>(options=MeshOptions(), **dims)``
with documented default dimensions in SI units. It must be called inside
:func:`meshes.session.gmsh_session` and returns ``gmsh.model`` holding a
generated mesh with one physical volume per material (named after the
material in :mod:`reference.materials`) and one named physical surface per
interface patch. This package knows gmsh only.
"""
from core.errors import InputError, MeshError, NomoError
from meshes import session as _session  # noqa: F401 - first import of gmsh, with Ctrl-C given back to Python
from meshes.options import MeshOptions

__all__ = ["InputError", "MeshError", "MeshOptions", "NomoError"]
