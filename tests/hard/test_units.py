"""Hard case 13: units — SI and mm–t–s give the same physical answer.

Difficulty: nomo's numbers are SI by convention, but nothing forces a user's mesh and material
into metres: in mm–t–s (mm, tonne, s; force N, stress MPa, density t/mm³) every matrix entry
changes scale (K by 1e-3, M by 1e3), so any absolute tolerance, shift or threshold hidden in the
code would change the answer. Stable behaviour: the same bar gives the same frequencies (Hz in
both systems) and the same static deflection (×1000 in mm) to 1e-8 relative.

Tolerance: both are the same discrete problem with every entry scaled by a power of ten; in
floating point each assembly rounds differently, by ε relative per entry, so answers differ by
≤ κ·ε·(a few): κ(K) of this stubby bar (0.3 × 0.03 × 0.04 m, 30 mm Q2 hexahedra) is ~1e5
(tests/reference/conditioning.py's closed form scales as (L/h)²(L/size)²), i.e. ~1e-10; the
eigen solves converge to residual 1e-10, which enters the eigenvalues squared. 1e-8 is wide
against these and fails on any unit-dependent constant (a shift in (rad/s)², a tolerance in m).
"""
from __future__ import annotations

import pytest
from mpi4py import MPI

from meshes import registry
from meshes.options import MeshOptions
from reduction.eigenmodes import eigenmodes
from reduction.static_modes import static_modes
from reduction.unit_loads import unit_loads
from reference import dolfinx_compat as dfx
from reference.body_mesh import from_gmsh_model
from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
from reference.interfaces import interface
from reference.materials import material
from reference.supports import clamp_patches

SYSTEMS = {"SI": (1.0, "E=210e9,nu=0.3,rho=7850"), "mm-t-s": (1e3, "E=210000,nu=0.3,rho=7.85e-9")}


def _solve(scale, mat):
    body = from_gmsh_model(MPI.COMM_WORLD, lambda g: registry.build(
        "bar", MeshOptions(size=0.03 * scale, hex=True, order=2),
        {"length": 0.3 * scale, "width": 0.03 * scale, "height": 0.04 * scale}), source="bar")
    eb = elastic_body(body, degree=2, materials={"steel": material(mat)})
    K, M = assemble_stiffness(eb), assemble_mass(eb)
    free = eigenmodes(K, M, 4, free=True, coords=eb.owned_node_coordinates())
    bcs = clamp_patches(eb.V, body, ("end0",))
    Kc = assemble_stiffness(eb, bcs)
    tip = interface(eb, "end1")
    loads = unit_loads({"end1": tip}, {"end1": ("Fy",)})
    for _, p in loads:
        dfx.set_bc(p, bcs)
    u = static_modes(Kc, loads).vectors[0]
    return free.frequencies_hz, tip.motion(u)


@pytest.fixture(scope="module")
def answers():
    return {name: _solve(*spec) for name, spec in SYSTEMS.items()}


def test_frequencies_are_the_same_in_si_and_mm_t_s(answers):
    f_si, f_mm = answers["SI"][0], answers["mm-t-s"][0]
    assert f_si == pytest.approx(f_mm, rel=1e-8)


def test_static_deflection_is_the_same_in_si_and_mm_t_s(answers):
    """1 N at the tip: translations ×1000 (m → mm), rotations the same (rad)."""
    m_si, m_mm = answers["SI"][1], answers["mm-t-s"][1]
    assert m_mm[:3] == pytest.approx(1e3 * m_si[:3], rel=1e-8, abs=1e-8 * 1e3 * abs(m_si[1]))
    assert m_mm[3:] == pytest.approx(m_si[3:], rel=1e-8, abs=1e-8 * abs(m_si).max() / 0.3)
