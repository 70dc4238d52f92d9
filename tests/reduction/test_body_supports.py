"""Supports by component in body files (`nomo reduce`, [frame] type = "supported").

A body file's [[supports]] hold those components in the FE model the modes are computed on, as SIMPACK's
FEMBS or a Craig–Bampton reduction holds the boundary DOFs; the reduced body is then attached to ground or
a joint there. Checked here on a second route: the simply supported plate of
tests/reference/test_group_supports.py (coarser: 8 Q2 hexahedra across, 2 layers) reduced by `nomo reduce`
gives the eigenfrequencies of `nomo modes --support` on the same mesh; a supported frame holding one
interface in all six components gives the clamped frame's modes; the bad combinations are refused before
any mesh is built (a mechanism before any matrix is assembled).
"""
from __future__ import annotations

import math

import gmsh
import h5py
import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from meshes.gmsh_tools import add_physical, entities_in_box
from meshes.options import MeshOptions
from meshes.primitives import build_plate
from meshes.session import gmsh_session
from reduction.body_file import load_body_file, parse_body_file
from tests.conftest import run_nomo, run_nomo_json
from tests.tolerances import eig_bound, gamma

A, H, N = 0.5, 0.005, 8
pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="runs nomo in subprocesses and compares files")

PLATE = """title = "plate simply supported on the edges of its bottom face"
[mesh]
file = "{msh}"
[element]
degree = 2
[interfaces.top]
surface = "side_y1"
carries = "forces"
[[supports]]
curve = "edges"
components = ["uy"]
[[supports]]
point = "c0"
components = ["ux", "uz"]
[[supports]]
point = "c1"
components = ["uz"]
[frame]
type = "supported"
[modes]
eigen = 4
frm = ["top"]
modal_derivatives = 2
[options]
mode_shapes = true
"""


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


def test_reduced_plate_has_the_frequencies_of_nomo_modes_with_the_same_supports(plate_msh, tmp_path):
    from reference.body_mesh import read_msh
    from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
    from tests.reduction.scales import omega_max_sq

    (tmp_path / "plate.toml").write_text(PLATE.format(msh=plate_msh))
    red = run_nomo_json(["reduce", tmp_path / "plate.toml", "-o", tmp_path / "plate.h5", "--quiet"])
    modes = run_nomo_json(["modes", plate_msh, "--support", "edges:uy", "--support", "c0:ux,uz", "--support",
                           "c1:uz", "--n", "4", "-o", tmp_path / "modes.xdmf", "--quiet"])
    assert red["frame"] == "supported" and red["supports"] == ["curve edges: uy", "point c0: ux,uz", "point c1: uz"]
    f_red = np.array([f["frequency_hz"] for f in red["frequencies_hz"] if f["kind"] == "eigen"])
    f_modes = np.array(modes["frequencies_hz"])
    # The same discrete problem (K, M with the same Dirichlet rows) solved twice: each eigenvalue within
    # eig_bound(ω_max², ω²) of the exact one, a frequency half of that, twice for two runs (as
    # test_bar_frequencies.py's two-rank check); ω_max² of the free plate bounds the supported one's. A
    # component held otherwise (uz instead of uy on the edges, a point support lost) moves them by O(1).
    eb = elastic_body(read_msh(plate_msh, MPI.COMM_SELF), degree=2)
    bound = eig_bound(omega_max_sq(assemble_stiffness(eb), assemble_mass(eb)), (2 * math.pi * f_modes) ** 2)
    assert f_red.size == 4 and np.all(np.abs(f_red / f_modes - 1) <= bound), (f_red, f_modes, bound)
    kinds = [f["kind"] for f in red["frequencies_hz"]]
    assert "frm" in kinds and "modal_derivative" in kinds      # the frm of the top's loads and θ_ij join
    with h5py.File(tmp_path / "plate.h5", "r") as h:
        assert h.attrs["frame"] == "supported" and h.attrs["supports"] == "curve edges: uy; point c0: ux,uz; point c1: uz"
        X, Phi = h["mesh/node_coordinates"][()], h["modes/shapes"][()]
        mass, nodal_mass = float(h["invariants/mass"][()]), h["invariants/nodal_mass_matrix"][()]
    # every mode holds uy = 0 at every node of the bottom face's edges (the Dirichlet rows: exactly), the frm
    # and modal derivatives too, whose loads there go into the supports (not zeroed: θ_ij is largest there)
    edge = (np.abs(X[:, 1]) < 1e-12) & ((np.minimum(X[:, 0], A - X[:, 0]) < 1e-12)
                                        | (np.minimum(X[:, 2], A - X[:, 2]) < 1e-12))
    assert edge.sum() == 4 * 2 * N
    assert np.all(Phi.reshape(X.shape[0], 3, -1)[edge, 1, :] == 0.0)
    # the invariants are the whole body's: Φ_tᵀ M Φ_t = m I with the unsupported M (rows cut at the supported
    # DOFs would lose the edge nodes' share, ~1e-2 of m in y) — a sum of n_dofs products, to γ_n
    assert mass == pytest.approx(2700.0 * A * A * H, rel=1e-12)
    assert np.abs(nodal_mass - mass * np.eye(3)).max() <= gamma(X.size) * mass


@pytest.mark.mpi
@pytest.mark.roundoff
def test_supported_plate_reduces_alike_on_two_ranks(plate_msh, tmp_path):
    """The supports are found rank by rank (owned and ghost DOFs) and the unsupported M assembled on each part:
    the same frequencies (within eig_bound twice, as above) and the same whole-body invariants."""
    from reference.body_mesh import read_msh
    from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
    from tests.reduction.scales import omega_max_sq

    (tmp_path / "plate.toml").write_text(PLATE.format(msh=plate_msh))
    one = run_nomo_json(["reduce", tmp_path / "plate.toml", "-o", tmp_path / "one.h5", "--quiet"])
    two = run_nomo_json(["reduce", tmp_path / "plate.toml", "-o", tmp_path / "two.h5", "--quiet"], ranks=2)
    assert two["ranks"] == 2 and two["n_dofs"] == one["n_dofs"]
    f1 = np.array([f["frequency_hz"] for f in one["frequencies_hz"] if f["kind"] == "eigen"])
    f2 = np.array([f["frequency_hz"] for f in two["frequencies_hz"] if f["kind"] == "eigen"])
    eb = elastic_body(read_msh(plate_msh, MPI.COMM_SELF), degree=2)
    bound = 2 * eig_bound(omega_max_sq(assemble_stiffness(eb), assemble_mass(eb)), (2 * math.pi * f1) ** 2)
    assert np.all(np.abs(f2 / f1 - 1) <= bound), (np.abs(f2 / f1 - 1), bound)
    with h5py.File(tmp_path / "one.h5", "r") as a, h5py.File(tmp_path / "two.h5", "r") as b:
        m = float(a["invariants/mass"][()])
        # sums of n_dofs products in another order: γ_n of the mass each
        assert np.abs(a["invariants/nodal_mass_matrix"][()] - b["invariants/nodal_mass_matrix"][()]).max() \
            <= 2 * gamma(one["n_dofs"]) * m


BAR = """title = "bar held at its root"
[mesh]
builder = "bar"
params = {{ length = 0.5, width = 0.02, height = 0.02 }}
size = 0.01
hex = true
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
{frame}
[modes]
eigen = 4
"""
CLAMPED = '[frame]\ntype = "clamped"\ninterface = "root"'
SUPPORTED = '[[supports]]\ninterface = "root"\n[frame]\ntype = "supported"'


def test_supported_frame_holding_one_interface_is_the_clamped_frame(tmp_path):
    """[[supports]] interface = "root" (Bᵀu = 0, all six) under type = "supported" is the clamped frame at root:
    the same constrained eigenproblem, reached through the supports' constraint rows instead of the frame's."""
    out = {}
    for name, frame in (("clamped", CLAMPED), ("supported", SUPPORTED)):
        (tmp_path / f"{name}.toml").write_text(BAR.format(frame=frame))
        out[name] = run_nomo_json(["reduce", tmp_path / f"{name}.toml", "-o", tmp_path / f"{name}.h5", "--quiet"])
    from reference.elasticity import assemble_mass, assemble_stiffness, elastic_body
    from reference.model import load_body_mesh
    from tests.reduction.scales import omega_max_sq

    fc = np.array([f["frequency_hz"] for f in out["clamped"]["frequencies_hz"]])
    fs = np.array([f["frequency_hz"] for f in out["supported"]["frequencies_hz"]])
    # the same constrained eigenproblem solved twice: within eig_bound(ω_max², ω²) each (as above); ω_max² of
    # the free bar bounds the held one's. A support lost or doubled is another body: O(1).
    case = load_body_file(str(tmp_path / "clamped.toml")).case
    eb = elastic_body(load_body_mesh(case, MPI.COMM_SELF), degree=case.degree, materials=case.materials)
    bound = eig_bound(omega_max_sq(assemble_stiffness(eb), assemble_mass(eb)), (2 * math.pi * fc) ** 2)
    assert fc.size == 4 and np.all(np.abs(fs / fc - 1) <= bound), (fs, fc, bound)
    assert out["supported"]["supports"] == ["interface root: ux,uy,uz,rx,ry,rz"]


def _body(extra: dict) -> dict:
    raw = {"mesh": {"builder": "bar"}, "interfaces": {"root": {"surface": "end0"}}, "modes": {"eigen": 2}}
    raw.update(extra)
    return raw


@pytest.mark.parametrize("extra, words", [
    ({"supports": [{"curve": "edges", "components": ["uy"]}]}, "with the Buckens frame: its modes are those of the "
                                                                 "free body"),
    ({"supports": [{"point": "c0"}], "frame": {"type": "clamped", "interface": "root"}},
     'add \\[\\[supports\\]\\] interface = "root" \\(all six components'),
    ({"frame": {"type": "supported"}}, "but the file has none"),
    ({"frame": {"type": "supported", "interface": "root"}}, "only used with type = \"clamped\""),
    ({"supports": [{"curve": "edges", "components": ["rx"]}], "frame": {"type": "supported"}}, "components \\['rx'\\]"),
    ({"supports": [{"interface": "tip"}], "frame": {"type": "supported"}}, "interface = 'tip' is not defined"),
    ({"supports": {"curve": "edges"}, "frame": {"type": "supported"}}, "give \\[\\[supports\\]\\] tables"),
])
def test_bad_support_combinations_are_refused_when_the_file_is_read(extra, words):
    with pytest.raises(InputError, match=words):
        parse_body_file(_body(extra), source="b.toml")


def test_supports_that_leave_a_mechanism_stop_before_assembly(plate_msh, tmp_path):
    """The edges alone (uy) leave the plate free to slide and turn in its plane: exit 2, no file written."""
    text = PLATE.format(msh=plate_msh)
    cut = text.index("[[supports]]\npoint")
    (tmp_path / "edges.toml").write_text(text[:cut] + text[text.index("[frame]"):])
    assert len(load_body_file(str(tmp_path / "edges.toml")).case.supports) == 1
    p = run_nomo(["reduce", tmp_path / "edges.toml", "-o", tmp_path / "edges.h5"], check=False)
    assert p.returncode == 2, p.stderr
    assert "the supports leave a mechanism (3 free rigid-body motion" in p.stderr, p.stderr
    assert "mesh and interfaces" in p.stderr and "assembled K and M" not in p.stderr and not (tmp_path / "edges.h5").exists()
