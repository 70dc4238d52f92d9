"""Everything DOLFINx: meshes into DOLFINx, materials, forms, assembly, nodal reference solutions.

Only :mod:`reference.dolfinx_compat` branches on the DOLFINx version.
"""
