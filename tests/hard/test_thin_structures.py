"""Hard case 5: thin structures — shear locking, flat cells, and plates thinner than the geometry kernel.

Difficulty: solid elements of degree 1 lock in bending on a thin body: a 1 m × 20 mm × 1 mm
steel strip clamped at one end, one layer of 20 mm cells, gives 14.8 Hz (linear tetrahedra)
against 0.8355 Hz from beam theory — a wrong number with exit 0. Quadratic elements on cells far
wider than thick are ill-conditioned: P2 on a 0.3 mm strip fails the eigen residual check, and
the error said nothing of why. A 0.1 mm plate could not be meshed: the face search tolerance
(1e-3 of the thickness) fell below the enlargement of OCC's bounding boxes, and the error
blamed the empty group `end0`.

Stable behaviour: reference/thin_body.py measures slenderness, layers and cell aspect before
any solve and warns (NumericalWarning) with the fix — quadratic elements, hexahedra, more
layers; a solver error on such a mesh names the likely cause; the recommended option
(quadratic hexahedra, in-plane size 8 mm) is within 2 % of beam theory and draws no warning;
meshes/primitives.py meshes the 0.1 mm plate and names the real limit below 2 µm.

Reference: the clamped–free Euler–Bernoulli beam, f₁ = 1.8751²/(2π) √(EI/(ρAL⁴)).
"""
from __future__ import annotations

import math
import warnings

import pytest
from mpi4py import MPI

from core.errors import InputError, NumericalError, NumericalWarning
from meshes import registry
from meshes.options import MeshOptions
from meshes.session import gmsh_session
from reduction.modal_analysis import modal_analysis
from reference.body_mesh import from_gmsh_model

E, RHO, L, W = 210e9, 7850.0, 1.0, 0.02


def beam_f1(t: float) -> float:
    """First bending frequency (Hz) of the clamped–free strip of thickness t (m), bending across t."""
    return 1.8751**2 / (2 * math.pi) * math.sqrt(E * t**2 / (12 * RHO)) / L**2


def _strip(t, size, hex):
    return from_gmsh_model(MPI.COMM_WORLD, lambda g: registry.build(
        "bar", MeshOptions(size=size, hex=hex, order=1), {"length": L, "width": W, "height": t}), source="strip")


def _modes(body, degree):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ma = modal_analysis(body, n=1, degree=degree, fix=("end0",))
    return ma, [str(w.message) for w in caught if issubclass(w.category, NumericalWarning)]


def test_linear_elements_on_a_thin_strip_warn_of_locking():
    """P1 tetrahedra, one layer, cells 20× wider than thick: the locked answer comes with a warning and the fix."""
    ma, caught = _modes(_strip(0.001, 0.02, hex=False), 1)
    f1 = ma.frequencies_hz[0]
    # The difficulty is real: more than 5× too stiff (measured 17.7×); a warning is the only defence.
    assert f1 > 5 * beam_f1(0.001)
    locking = [m for m in caught if "shear locking" in m]
    assert len(locking) == 1, caught
    assert "--degree 2" in locking[0] and "hex = true" in locking[0] and "layers" in locking[0]
    # The principal axes of an unstructured node cloud tilt slightly off the box axes (measured 3e-6
    # relative here); slenderness only decides against a threshold of 10, so 1 % is ample.
    assert ma.body.thin.slenderness == pytest.approx(L / 0.001, rel=1e-2)


def test_quadratic_hexahedra_are_the_recommended_option():
    """Q2 hexahedra of 8 mm (cells 8× wider than thick): no warning, f₁ within 2 % of beam theory."""
    ma, caught = _modes(_strip(0.001, 0.008, hex=True), 2)
    assert not caught, caught
    # 2 %: beam theory leaves out the clamp's Poisson restraint over a root zone ~ the width
    # (O(ν²·W/L) = 0.2 %) and the strip's plate action (b/t = 20 but L/b = 50: beam-like); Q2 with
    # 125 cells along is converged to 1e-4. The locked P1 answer above is off by 1700 %.
    assert ma.frequencies_hz[0] == pytest.approx(beam_f1(0.001), rel=2e-2)


def test_flat_quadratic_cells_failing_the_residual_check_say_why():
    """P2 tetrahedra 67× wider than thick (0.3 mm strip): the residual error names the flat cells and the fix."""
    body = _strip(0.0003, 0.02, hex=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        try:
            ma = modal_analysis(body, n=1, degree=2, fix=("end0",))
        except NumericalError as exc:
            text = str(exc)
            assert "residual" in text and "likely cause" in text and "wider than thick" in text, text
            assert "hex = true" in text
            return
    # Where the solver's round-off happens to stay within the limit, the mesh still carries the finding.
    assert ma.body.thin.findings and "wider than thick" in ma.body.thin.findings[-1]


def test_a_tenth_of_a_millimetre_plate_meshes():
    """The 0.1 mm plate (hexahedra) meshes with all six faces tagged: end0 is no longer lost."""
    with gmsh_session(verbosity=0):
        registry.build("plate", MeshOptions(size=0.1, hex=True), {"height": 1e-4})
        import gmsh

        names = {gmsh.model.getPhysicalName(d, t) for d, t in gmsh.model.getPhysicalGroups(2)}
    assert names == {"end0", "end1", "side_x0", "side_x1", "side_y0", "side_y1"}


def test_thinner_than_the_geometry_kernel_names_the_dimension():
    """1.5 µm: an InputError names `height`, the value and the limit, not an empty group."""
    with gmsh_session(verbosity=0), pytest.raises(InputError, match=r"`height` = 1.5e-06 m is below what gmsh"):
        registry.build("plate", MeshOptions(size=0.1, hex=True), {"height": 1.5e-6})
