"""Boxes: a bar and a plate, the simplest bodies (closed-form checks, convergence studies).

Both are the box x in [0, width], y in [0, height], z in [0, length] (m),
corner at the origin, with every face an interface patch:

===========  ============
``end0``     z = 0
``end1``     z = length
``side_x0``  x = 0
``side_x1``  x = width
``side_y0``  y = 0
``side_y1``  y = height
===========  ============

The bar and the plate differ in their default dimensions and in how the
element size and the layers are chosen:

* bar: default size min(width, height)/2; free tetrahedra at that size, or
  hexahedra with ceil(dim/size) divisions in every direction, so ``size``
  alone sets the resolution (a refinement study halves it).
* plate: default size min(width, length)/20 (in plane); the face y = 0 is
  meshed in plane and extruded through the thickness (``height``) in
  ``options.layers`` layers of hexahedra or of prisms split into tetrahedra;
  ceil(dim/size) divisions in plane for hexahedra.

The module holds two builders, so :data:`DEFAULTS` is keyed by builder name
(the registry reads ``DEFAULTS["bar"]``); :data:`INTERFACES` is shared.
``options.refine`` is ignored: every face is an interface patch, so local
refinement at the patches would only be a finer global size.
"""
from __future__ import annotations

import math
import re

import gmsh

from core.errors import InputError
from meshes.gmsh_tools import add_physical, entities_in_box, generate, set_global_size
from meshes.options import MeshOptions

INTERFACES = ("end0", "end1", "side_x0", "side_x1", "side_y0", "side_y1")

BAR_DEFAULTS = {"length": 1.0, "width": 0.05, "height": 0.05, "material": "steel"}
PLATE_DEFAULTS = {"length": 1.0, "width": 1.0, "height": 0.01, "material": "steel"}
# The registry reads DEFAULTS per builder; this module holds two builders.
DEFAULTS = {"bar": BAR_DEFAULTS, "plate": PLATE_DEFAULTS}

# Enlargement of OCC bounding boxes, m (shape tolerance 1e-7, up to ~1e-6 after transformations).
OCC_BOX_TOLERANCE = 1e-6

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def build_bar(
    options: MeshOptions = MeshOptions(),
    *,
    length: float = BAR_DEFAULTS["length"],
    width: float = BAR_DEFAULTS["width"],
    height: float = BAR_DEFAULTS["height"],
    material: str = BAR_DEFAULTS["material"],
) -> gmsh.model:
    """A bar: the box [0, width] x [0, height] x [0, length] (m), long axis z.

    Default size min(width, height)/2: the default bar (1 m, 50 mm square)
    has about 2,000 nodes as 10-node tetrahedra. With ``options.hex`` the
    box is a structured grid of ceil(width/size) x ceil(height/size) x
    ceil(length/size) hexahedra. Physical volume: ``material``; physical
    surfaces: :data:`INTERFACES`. Call inside ``gmsh_session()``.
    """
    dims = _check_dims("bar", length=length, width=width, height=height, material=material)
    size = options.size_or(min(width, height) / 2)
    divisions = tuple(_divisions(d, size) for d in (width, height, length))
    return _build_box(options, size, divisions, **dims)


def build_plate(
    options: MeshOptions = MeshOptions(),
    *,
    length: float = PLATE_DEFAULTS["length"],
    width: float = PLATE_DEFAULTS["width"],
    height: float = PLATE_DEFAULTS["height"],
    material: str = PLATE_DEFAULTS["material"],
) -> gmsh.model:
    """A plate: the box [0, width] x [0, height] x [0, length] (m), thickness ``height`` (y).

    Default size min(width, length)/20. The face y = 0 is meshed in plane
    (quadrilaterals ceil(width/size) x ceil(length/size) with
    ``options.hex``, triangles otherwise) and extruded through the thickness
    in ``options.layers`` layers: hexahedra, or three tetrahedra per prism.
    Extrusion rather than free tetrahedra because a thin plate meshed
    freely at a size above its thickness gets sliver tetrahedra (seen at
    1 x 1 x 0.01 m, size 0.05). Physical volume: ``material``; physical
    surfaces: :data:`INTERFACES`. Call inside ``gmsh_session()``.
    """
    dims = _check_dims("plate", length=length, width=width, height=height, material=material)
    size = options.size_or(min(width, length) / 20)
    gmsh.model.add("plate")
    occ = gmsh.model.occ
    face = occ.addRectangle(0.0, 0.0, 0.0, width, length)
    occ.rotate([(2, face)], 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, math.pi / 2)  # (x, y, 0) -> (x, 0, y)
    out = occ.extrude([(2, face)], 0.0, height, 0.0, numElements=[int(options.layers)], recombine=options.hex)
    occ.synchronize()
    set_global_size(size)
    if options.hex:
        for c in _boundary_curves([face]):
            x0, _, z0, x1, _, z1 = gmsh.model.getBoundingBox(1, c)
            along_x = (x1 - x0) > (z1 - z0)
            gmsh.model.mesh.setTransfiniteCurve(c, _divisions(width if along_x else length, size) + 1)
        gmsh.model.mesh.setTransfiniteSurface(face)
        gmsh.model.mesh.setRecombine(2, face)
    volumes = [t for d, t in out if d == 3]
    return _tag_and_generate(options, volumes, **dims)


def _build_box(options: MeshOptions, size: float, divisions: tuple[int, int, int], *,
               length: float, width: float, height: float, material: str) -> gmsh.model:
    gmsh.model.add("box")
    box = gmsh.model.occ.addBox(0.0, 0.0, 0.0, width, height, length)
    gmsh.model.occ.synchronize()
    set_global_size(size)
    if options.hex:
        _make_transfinite(box, divisions)

    return _tag_and_generate(options, [box], length=length, width=width, height=height, material=material)


def _tag_and_generate(options: MeshOptions, volumes: list[int], *,
                      length: float, width: float, height: float, material: str) -> gmsh.model:
    add_physical(3, volumes, material)
    hi = (width, height, length)
    faces = {
        "end0": ((0, 0, 0), (width, height, 0)),
        "end1": ((0, 0, length), hi),
        "side_x0": ((0, 0, 0), (0, height, length)),
        "side_x1": ((width, 0, 0), hi),
        "side_y0": ((0, 0, 0), (width, 0, length)),
        "side_y1": ((0, height, 0), hi),
    }
    # The faces are found by bounding box. OCC enlarges every bounding box by its shape tolerance
    # (~1e-7 m, more after a rotation), so the search tolerance must exceed that: 1e-3 of the smallest
    # dimension alone is 1e-7 m for a 0.1 mm plate, which found no face ("group 'end0' would be empty").
    # It must also stay below half the smallest face spacing, or a face would be found on the opposite side.
    tol = max(1e-3 * min(hi), OCC_BOX_TOLERANCE)
    if not tol < 0.5 * min(hi):
        smallest = ("width", "height", "length")[hi.index(min(hi))]
        raise InputError(f"{'plate' if gmsh.model.getCurrent() == 'plate' else 'bar'}: `{smallest}` "
                         f"= {min(hi):.3g} m is below what gmsh's geometry kernel resolves (its bounding boxes are "
                         f"enlarged by about {OCC_BOX_TOLERANCE:.0e} m, so the faces cannot be told apart); give "
                         f"`{smallest}` >= {2 * OCC_BOX_TOLERANCE:.0e} m, or model the body in mm")
    for name in INTERFACES:
        lo, up = faces[name]
        add_physical(2, entities_in_box(2, lo, up, tol), name)
    generate(options)
    return gmsh.model


def _make_transfinite(box: int, divisions: tuple[int, int, int]) -> None:
    """Structured hexahedra: each box edge gets the divisions of the axis it runs along."""
    surfaces = [t for _, t in gmsh.model.getBoundary([(3, box)], combined=False, oriented=False)]
    for c in _boundary_curves(surfaces):
        x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(1, c)
        axis = max(range(3), key=lambda k: (x1 - x0, y1 - y0, z1 - z0)[k])
        gmsh.model.mesh.setTransfiniteCurve(c, divisions[axis] + 1)
    for s in surfaces:
        gmsh.model.mesh.setTransfiniteSurface(s)
        gmsh.model.mesh.setRecombine(2, s)
    gmsh.model.mesh.setTransfiniteVolume(box)


def _boundary_curves(surfaces: list[int]) -> list[int]:
    return sorted({abs(t) for _, t in gmsh.model.getBoundary([(2, s) for s in surfaces],
                                                            combined=False, oriented=False)})


def _divisions(extent: float, size: float) -> int:
    # 1e-9 keeps an exact multiple (length 1, size 0.025) from rounding up to 41.
    return max(1, math.ceil(extent / size - 1e-9))


def _check_dims(builder: str, *, material: str, **lengths: float) -> dict:
    for key, value in lengths.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise InputError(f"{builder}: `{key}` = {value!r}: must be a positive length in m (e.g. {key}=0.05)")
    if not isinstance(material, str) or not _NAME.match(material):
        raise InputError(
            f"{builder}: `material` = {material!r}: must be a material name from the library "
            "(steel, aluminium, titanium, cfrp_qi, panel_sandwich); the physical volume is named after it"
        )
    return dict(lengths, material=material)
