"""Supports by component on physical curves (edges) and points: a simply supported plate against Navier.

A square aluminium plate a × a × h (a = 0.5 m, h = 5 mm, a/h = 100) rests on the four edges of its
bottom face (uy = 0 on the physical curve `edges`), held in its plane by two corner points (ux, uz at
one, uz at the next: statically determinate), under a uniform pressure q on its top face. Kirchhoff's
centre deflection is Navier's double series, w = 16 q a⁴/(π⁶ D) Σ_{m,n odd} (−1)^((m+n)/2−1) /
(m n (m² + n²)²), D = E h³ / 12(1 − ν²), summed here to m, n < 400 (the terms fall as 1/(m n)⁵: the
remainder is below 1e-10 of the sum).

Tolerance: the issue's 1 %. What separates the solid from Kirchhoff's plate, each relative to w:
transverse shear (Mindlin's term, Σ of the Marcus moment over κGh: 5.4e-4 at a/h = 100), the
through-thickness stresses (O((h/a)²)), and the support itself: an edge of the bottom face held is a
line support of a solid, whose reaction concentrates near the line and adds a local deflection of
relative size O(h/a · log(h/size)) — measured 0.39 % with 20 and 0.56 % with 30 elements across
(the log), against 1.4 % at a/h = 50, so the thin plate is what makes 1 % a statement about
the supports and not about the idealisation. Q2 hexahedra in 2 layers carry the bending exactly through
the thickness (their displacement is quadratic in y).
"""
from __future__ import annotations

import math

import gmsh
import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from meshes.gmsh_tools import add_physical, entities_in_box
from meshes.options import MeshOptions
from meshes.primitives import build_plate
from meshes.session import gmsh_session
from reference.analyses.linear_static import solve
from reference.case import parse_case
from reference.model import build_model

A, H, N = 0.5, 0.005, 20
E, NU = 70e9, 0.33                      # aluminium, reference/materials.py
FORCE = 250.0                           # N on the top face: q = FORCE / A² = 1000 Pa


def navier_centre(q, a, h, E, nu, terms=400):
    D = E * h ** 3 / (12 * (1 - nu ** 2))
    s = sum((-1) ** ((m + n) // 2 - 1) / (m * n * (m * m + n * n) ** 2)
            for m in range(1, terms, 2) for n in range(1, terms, 2))
    return 16 * q * a ** 4 / (math.pi ** 6 * D) * s


@pytest.fixture(scope="module")
def plate_msh(tmp_path_factory):
    path = tmp_path_factory.mktemp("plate") / "plate.msh"
    with gmsh_session(verbosity=0):
        build_plate(MeshOptions(hex=True, layers=2, size=A / N, order=2), length=A, width=A, height=H,
                    material="aluminium")
        add_physical(1, entities_in_box(1, (-1, -1e-9, -1), (2, 1e-9, 2)), "edges")      # the 4 edges of y = 0
        add_physical(0, entities_in_box(0, (-1e-9, -1e-9, -1e-9), (1e-9, 1e-9, 1e-9)), "c0")
        add_physical(0, entities_in_box(0, (A - 1e-9, -1e-9, -1e-9), (A + 1e-9, 1e-9, 1e-9)), "c1")
        gmsh.option.setNumber("Mesh.SaveAll", 0)
        gmsh.write(str(path))
    return str(path)


def _case(msh, supports, source):
    return parse_case({"title": "plate", "mesh": {"file": msh}, "element": {"degree": 2},
                       "interfaces": {"top": {"surface": "side_y1"}}, "supports": supports,
                       "loads": [{"interface": "top", "force": [0.0, -FORCE, 0.0]}],
                       "analysis": {"type": "linear_static"}}, source=source)


SIMPLY_SUPPORTED = [{"curve": "edges", "components": ["uy"]}, {"point": "c0", "components": ["ux", "uz"]},
                    {"point": "c1", "components": ["uz"]}]


def test_simply_supported_plate_matches_navier(plate_msh, tmp_path):
    model = build_model(_case(plate_msh, SIMPLY_SUPPORTED, str(tmp_path / "plate.toml")), MPI.COMM_WORLD)
    assert len(model.dirichlet) == 4 and not model.constraint_vecs
    u, _ = solve(model)
    X = model.eb.owned_node_coordinates()
    U = u.getArray(readonly=True).reshape(-1, 3)
    centre = np.argmin(np.linalg.norm(X - [A / 2, H / 2, A / 2], axis=1))
    assert np.linalg.norm(X[centre] - [A / 2, H / 2, A / 2]) < 1e-12      # a node of the mid-plane's centre
    w = -U[centre, 1]
    ref = navier_centre(FORCE / A ** 2, A, H, E, NU)
    assert w == pytest.approx(ref, rel=0.01), (w, ref, w / ref - 1)
    # the edges are held in uy only: every node of the bottom edges has uy = 0 exactly, and the edge's
    # other displacements are free (the plate's edges draw in as it bends)
    bottom_edge = (X[:, 1] < 1e-12) & ((X[:, 0] < 1e-12) | (X[:, 0] > A - 1e-12))
    assert bottom_edge.sum() > 2 * N
    assert np.all(U[bottom_edge, 1] == 0.0)
    assert np.abs(U[bottom_edge, 0]).max() > 1e-3 * w


def test_edges_alone_leave_the_in_plane_motions_free(plate_msh, tmp_path):
    with pytest.raises(InputError, match="the supports leave a mechanism \\(3 free rigid-body motion"):
        build_model(_case(plate_msh, SIMPLY_SUPPORTED[:1], str(tmp_path / "p.toml")), MPI.COMM_WORLD)


def test_group_support_errors(plate_msh, tmp_path):
    src = str(tmp_path / "p.toml")
    with pytest.raises(InputError, match="no physical curve of that name \\(physical curves: edges\\)"):
        build_model(_case(plate_msh, [{"curve": "rim", "components": ["uy"]}] + SIMPLY_SUPPORTED[1:], src),
                    MPI.COMM_WORLD)
    with pytest.raises(InputError, match="give exactly one of interface = NAME"):
        _case(plate_msh, [{"curve": "edges", "point": "c0"}], src)
    with pytest.raises(InputError, match="fixes the displacements of its nodes"):
        _case(plate_msh, [{"curve": "edges", "kind": "interface"}], src)
    with pytest.raises(InputError, match="components \\['rx'\\]"):
        _case(plate_msh, [{"point": "c0", "components": ["rx"]}], src)


def test_nomo_modes_with_supports_gives_the_simply_supported_plate_frequency(plate_msh, tmp_path):
    """`nomo modes --support`: the (1, 1) mode of the same plate, ω = 2π²/a² √(D/ρh) (Kirchhoff).

    Rotary inertia and shear lower it by O(π²(h/a)²) = 1e-3 of it at a/h = 100; the line supports (above)
    by less than their 0.4 % on the static deflection, which enters ω as its square root: 1 % holds.
    """
    from tests.conftest import run_nomo_json

    s = run_nomo_json(["modes", plate_msh, "--support", "edges:uy", "--support", "c0:ux,uz", "--support", "c1:uz",
                       "--n", "1", "-o", tmp_path / "modes.xdmf", "--quiet"])
    assert s["fixed"] == ["edges:uy", "c0:ux,uz", "c1:uz"]
    D = E * H ** 3 / (12 * (1 - NU ** 2))
    f11 = 2 * math.pi ** 2 / A ** 2 * math.sqrt(D / (2700.0 * H)) / (2 * math.pi)
    assert s["frequencies_hz"][0] == pytest.approx(f11, rel=0.01)


@pytest.mark.mpi
@pytest.mark.roundoff
def test_group_supports_give_the_same_frequencies_on_two_ranks(plate_msh, tmp_path):
    """The curve and point supports are found rank by rank (owned and ghost DOFs): the same discrete problem.

    As tests/reduction/test_bar_frequencies.py: each eigenvalue within eig_bound(ω_max², ω²) of the exact
    discrete one (ω_max² of the free plate bounds the supported one's), a frequency half of that, twice
    for two runs; a support missing on one rank's part of an edge moves the frequencies by far more.
    """
    from reference.body_mesh import read_msh
    from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
    from tests.conftest import run_nomo_json
    from tests.reduction.scales import omega_max_sq
    from tests.tolerances import eig_bound

    args = ["modes", plate_msh, "--support", "edges:uy", "--support", "c0:ux,uz", "--support", "c1:uz", "--n", "2",
            "--quiet"]
    one = run_nomo_json(args + ["-o", tmp_path / "one.xdmf"])
    two = run_nomo_json(args + ["-o", tmp_path / "two.xdmf"], ranks=2)
    assert two["ranks"] == 2 and two["n_dofs"] == one["n_dofs"]
    f1, f2 = np.array(one["frequencies_hz"]), np.array(two["frequencies_hz"])
    eb = elastic_body(read_msh(plate_msh, MPI.COMM_WORLD), degree=2)
    bound = eig_bound(omega_max_sq(assemble_stiffness(eb), assemble_mass(eb)), (2 * math.pi * f1) ** 2)
    assert np.all(np.abs(f2 / f1 - 1) <= bound), (np.abs(f2 / f1 - 1), bound)
