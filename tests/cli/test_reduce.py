"""`nomo reduce` and `nomo info BODY.h5` end to end: summary, file, 1 vs 2 ranks, input errors, examples."""
from __future__ import annotations

import glob
import os

import numpy as np
import pytest

from reduction.body_file import load_body_file
from reduction.modal_data import read_modal_data
from reduction.orthogonalise import CHECK_TOL
from tests.bar_inputs import BAR_MESH
from tests.conftest import ROOT, run_nomo, run_nomo_json
from tests.meshes.roundoff import NODE
from tests.tolerances import SAFETY, gamma

BODY = '\ntitle = "cli test bar"' + BAR_MESH + """carries = "forces"
[modes]
eigen = 4
frm = "all-interfaces"
omega0 = "half-first"
omega_max_hz = 30000.0
[options]
mode_shapes = true
damping = { type = "rayleigh", beta = 1e-6 }
"""


# The body above: a 0.4 x 0.08 x 0.05 m steel bar in hexahedra of 0.025 x 0.02 x 0.025 m (16 x 4 x 2 cells,
# box-shaped), Q2 displacements.
N_CELLS = 16 * 4 * 2
H_MIN = 0.02                                        # m, the smallest cell edge
X_BAR = float(np.linalg.norm([0.08, 0.05, 0.4]))   # m, the node farthest from the mesh origin
MASS = 7850 * 0.4 * 0.08 * 0.05                     # kg


def integral_rel(n_cells: int, h_min: float, x_max: float, n_q: int = 27) -> float:
    """Relative round-off bound of a DOLFINx volume integral ∫ρ f dV (f >= 0) over straight-sided box cells.

    The integral is exact for the element up to round-off: n_cells·n_q quadrature terms (n_q <= 27, the
    tensor Gauss rule DOLFINx takes for the integrands here, degree <= 5), summed to γ_n; each term's
    det J from columns Σ_a x_a ∂N_a/∂ξ_c (8 nodes, Σ_a |∂N_a/∂ξ_c| <= 2 for Q1 geometry) of nodes within
    NODE·X of the geometry: relative (NODE + γ_8)·2·X/h per column, three columns (box cells: no
    distortion factor); and γ_4 for the weight, ρ and f. Rigorous and kernel independent (Higham §3.1).
    """
    per_term = 3 * (NODE + gamma(8)) * 2 * x_max / h_min + gamma(4)
    return per_term + gamma(n_cells * n_q)


def coupling_bound(n_dofs: int) -> float:
    """Round-off bound of the frame-coupling cosines |aᵀMφ| / (‖a‖_M ‖φ‖_M) (a: a rigid motion).

    orthogonalise projects every mode twice against the rigid modes in M (orthogonal to working
    precision); the cosine is then an M-inner product computed as a sum over the n_dofs rows of products
    with rows of M (at most 375 nonzeros in a Q2/P2 row): round-off γ_(n_dofs + 375)·|a|ᵀ|M||φ|. The ratio
    of |M|- to M-inner products (|M| Σ / M Σ = 2.1 for the P2 tetrahedron's mass matrix, 1.5 for Q2) and
    the re-diagonalisation within a block (a combination of up to m orthogonal vectors: √m <= 3.5) are
    covered by SAFETY = 10. A frame that is not the mean-axis frame has cosines of 1e-2 and more.
    """
    return SAFETY * gamma(n_dofs + 375)


@pytest.fixture(scope="module")
def body(tmp_path_factory):
    path = tmp_path_factory.mktemp("reduce") / "bar.toml"
    path.write_text(BODY)
    return path


@pytest.fixture(scope="module")
def serial(body):
    out = body.with_name("bar1.h5")
    return run_nomo_json(["reduce", body, "-o", out, "--exudyn", body.with_name("bar1.npz")]), out


@pytest.mark.roundoff
def test_summary_and_file(serial):
    s, out = serial
    kinds = [f["kind"] for f in s["frequencies_hz"]]
    f = np.array([x["frequency_hz"] for x in s["frequencies_hz"]])
    # 4 eigenmodes, then 9 frm (root: 6 loads, tip: 3) minus those above 30 kHz, each named with its reason.
    assert kinds[:4] == ["eigen"] * 4 and set(kinds[4:]) == {"frm"}
    assert s["n_modes"] == len(kinds) == 13 - len(s["dropped"])
    assert all("above" in d["reason"] and d["value"] > 30000.0 for d in s["dropped"])
    assert np.all(np.diff(f[:4]) > 0) and np.all(np.diff(f[4:]) > 0) and f[4:].max() <= 30000.0
    assert s["n_dofs"] == 4455 and s["ranks"] == 1 and s["wall_s"] > 0
    assert {"assembly", "eigen", "frm", "invariants", "file"} <= set(s["timings_s"])
    # ∫ρ dV over box cells: exact up to round-off (integral_rel: 1.4e-12, the cancellation X/h = 20 of
    # the cells' Jacobians and γ_n over 3456 terms) and the closed form's 3 roundings
    assert s["mass_kg"] == pytest.approx(MASS, rel=integral_rel(N_CELLS, H_MIN, X_BAR) + gamma(3))
    bound = coupling_bound(s["n_dofs"])   # 1.1e-11 for these 4455 DOFs
    assert s["frame_coupling"]["translational"] < bound and s["frame_coupling"]["rotational"] < bound
    data = read_modal_data(str(out))
    assert np.array_equal(data.frequencies_hz, f) and data.kinds == kinds
    assert data["/modes/shapes"].shape == (4455, len(f))
    assert os.path.isfile(s["exudyn_file"])


def test_info_lists_the_modal_data_file(serial):
    s, out = serial
    info = run_nomo_json(["info", out])
    assert info["schema"] == "nomo-modal/1" and info["n_modes"] == s["n_modes"]
    assert [m["kind"] for m in info["modes"]] == [f["kind"] for f in s["frequencies_hz"]]
    assert set(info["interfaces"]) == {"root", "tip"} and info["interfaces"]["tip"]["carries"] == "forces"
    assert info["datasets"]["/invariants/inertia"] == [3, 3]
    assert info["damping"]["model"] == "rayleigh"
    assert len(info["provenance"]["mesh_hash"]) == 64 and "nomo reduce" in info["provenance"]["command_line"]
    text = run_nomo(["info", out]).stdout
    assert "nomo-modal/1" in text and "/invariants/psi_tilde_m_psi_tilde" in text and "tip" in text


@pytest.mark.mpi
def test_two_ranks_give_the_serial_modes(body, serial):
    """Frequencies to 1e-8 relative, interface motions Bᵀφ (which do not depend on the partition's DOF
    numbering) up to each mode's sign to 1e-8 of the column's largest entry.

    Both runs solve the same discrete problem to SLEPc's eps_tol = 1e-10 (relative residual) and differ in
    the assembly's summation order. Ritz values are Rayleigh quotients: their error is quadratic in the
    residual (≤ ‖r‖²/gap, ~1e-20); eigenvectors and the frm Ritz vectors (a 9 x 9 eigh after the solves)
    move by about ‖r‖/gap_rel, with relative gaps >= 0.2 between this bar's modes: 5e-10. The 1e-8
    covers that with the factor 20; the differences seen between runs are 1e-13 (frequencies) and
    7e-11 (motions). A normwise round-off bound is no help here: ε·κ(K) with κ ~ λ_max/λ_1 = 1.6e5 for
    this mesh gives 4e-8 for the lowest mode, and 1e-3 for the slender anti-roll bar; this tolerance is
    therefore set by the solver's tolerance and the gaps, not derived from round-off. A partition error
    (a shared DOF counted twice, a ghost not updated) moves frequencies by 1e-3 or more.

    The rigid invariants (mass, inertia: UFL forms, no solve) are round-off only: each run within
    integral_rel of the exact integral. The reduced stiffness ΦᵀKΦ: its off-diagonal is below
    orthogonalise's CHECK_TOL = 1e-10 of its largest entry in either run (atol 2·CHECK_TOL·max = 5.9 s⁻²);
    its diagonal holds Rayleigh quotients, whose normwise round-off bound BACKWARD·‖K‖ (‖K‖ ≈ λ_max ≈
    180 c_p²/h² = 1.6e13 s⁻² for Q2 cells of h = 0.02 m, c_p = 6000 m/s) is 3.6 s⁻², inside that atol.
    """
    s1, out1 = serial
    out2 = body.with_name("bar2.h5")
    s2 = run_nomo_json(["reduce", body, "-o", out2], ranks=2)
    assert s2["ranks"] == 2 and s2["n_dofs"] == s1["n_dofs"] and s2["n_modes"] == s1["n_modes"]
    f1 = np.array([x["frequency_hz"] for x in s1["frequencies_hz"]])
    f2 = np.array([x["frequency_hz"] for x in s2["frequencies_hz"]])
    assert np.max(np.abs(f2 / f1 - 1)) < 1e-8, np.abs(f2 / f1 - 1)
    d1, d2 = read_modal_data(str(out1)), read_modal_data(str(out2))
    for name in ("root", "tip"):
        a, b = d1[f"/interfaces/{name}/motion"], d2[f"/interfaces/{name}/motion"]
        sign = np.sign(np.sum(a * b, axis=0))
        err = np.abs(a - sign * b).max(axis=0) / np.abs(a).max(axis=0)
        assert err.max() < 1e-8, (name, err)
    rel = integral_rel(N_CELLS, H_MIN, X_BAR)
    assert abs(d1["/invariants/mass"] - d2["/invariants/mass"]) <= 2 * rel * MASS
    # inertia entries ∫ρ (x·x δ_ab − x_a x_b): terms of magnitude <= 2ρX², summing to <= 2 m X²
    assert np.abs(d1["/invariants/inertia"] - d2["/invariants/inertia"]).max() <= 2 * rel * 2 * MASS * X_BAR ** 2
    key = "/reduced/stiffness"
    assert np.allclose(d1[key], d2[key], rtol=1e-10, atol=2 * CHECK_TOL * np.abs(d1[key]).max()), key


@pytest.mark.parametrize("edit, message", [
    (("[modes]", "[modes]\nbogus = 1"), "unknown key 'bogus' in [modes]"),
    (("[modes]", "[frame]\ntype = \"clamped\"\ninterface = \"nowhere\"\n[modes]"),
     "needs interface = one of root, tip (got 'nowhere')"),
    (("eigen = 4", "recipe = \"F\""), "recipe = \"F\" needs omega_a_hz"),
    (("carries = \"forces\"", "carries = \"moments\""), "interfaces.tip.carries = 'moments'"),
    (("frm = \"all-interfaces\"", "frm = [\"tip\", \"elbow\"]"), "modes.frm names interface 'elbow'"),
    (("beta = 1e-6", "ratio = 0.1"), "type = \"rayleigh\" takes alpha"),
])
def test_input_errors_name_key_and_fix(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text(BODY.replace(*edit, 1))
    proc = run_nomo(["reduce", path, "-o", tmp_path / "bad.h5"], check=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and str(path) in proc.stderr, proc.stderr
    assert not (tmp_path / "bad.h5").exists()


def test_output_and_export_arguments_are_checked(body, tmp_path):
    proc = run_nomo(["reduce", body, "-o", tmp_path / "bar.hdf"], check=False)
    assert proc.returncode == 2 and "ending in .h5" in proc.stderr
    no_shapes = tmp_path / "noshapes.toml"
    no_shapes.write_text(BODY.replace("mode_shapes = true", "mode_shapes = false"))
    proc = run_nomo(["reduce", no_shapes, "--exudyn", tmp_path / "x.npz"], check=False)
    assert proc.returncode == 2 and "mode_shapes = true" in proc.stderr


EXAMPLES = sorted(glob.glob(os.path.join(ROOT, "examples", "bodies", "*.toml")))


@pytest.mark.parametrize("path", EXAMPLES, ids=[os.path.basename(p) for p in EXAMPLES])
def test_example_body_files_validate(path):
    bf = load_body_file(path)
    assert bf.carries and (bf.recipe.eigen or bf.recipe.recipe == "F")


def test_the_examples_are_there():
    names = {os.path.basename(p) for p in EXAMPLES}
    assert {"panel.toml", "yoke.toml", "antiroll_bar_lc3_F.toml"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[os.path.basename(p) for p in EXAMPLES])
def test_example_reduces_and_matches_a_free_free_modal_analysis(path, tmp_path):
    """Each example runs; its eigenmodes are `nomo modes`' free-free frequencies of the same mesh (a
    separate command: modal_analysis with its own rigid-mode deflation) to 1e-8, its mass is the mesh's
    volume integral of ρ (nomo info), and the modes satisfy the Buckens conditions to round-off.

    Frequencies: two solves of the same pencil, each to SLEPc's eps_tol = 1e-10 (relative residual); the
    Ritz values' error is quadratic in it, so 1e-8 is a solver-tolerance bound with a wide margin, not a
    round-off bound (a normwise one, ε·λ_max/λ_1, is vacuous for the anti-roll bar's 31 Hz mode).
    Mass: the same DOLFINx integral ∫ρ dV over the same cells with the same rule in both commands (in the
    reduction over the whole body, in nomo info per volume): they differ by round-off only, each within
    the mesh integral's round-off bound; measure_bound (gmsh's Gauss(3p) rule, which has at least as many
    points, on the same cells) bounds it. Buckens: coupling_bound (scaled by the DOFs).
    """
    s = run_nomo_json(["reduce", path, "-o", tmp_path / "body.h5"])
    bound = coupling_bound(s["n_dofs"])
    assert s["frame_coupling"]["translational"] < bound and s["frame_coupling"]["rotational"] < bound
    bf = load_body_file(path)
    msh = tmp_path / "body.msh"
    run_nomo(["mesh", bf.case.mesh.builder, "-o", msh])
    eigen = [f["frequency_hz"] for f in s["frequencies_hz"] if f["kind"] == "eigen"]
    modes = run_nomo_json(["modes", msh, "--n", len(eigen), "-o", tmp_path / "modes.xdmf"])
    assert np.max(np.abs(np.array(eigen) / np.array(modes["frequencies_hz"]) - 1)) < 1e-8
    info = run_nomo_json(["info", msh])
    import gmsh

    from meshes.session import gmsh_session
    from tests.meshes.roundoff import measure_bound
    with gmsh_session(verbosity=0):
        gmsh.open(str(msh))
        mass_bound = sum(measure_bound(3, name).measure * v["mass_kg"] / v["volume_m3"]
                         for name, v in info["volumes"].items())
    # each command's sum within mass_bound of the exact discrete integral; info adds the volumes up
    tol = 2 * mass_bound + gamma(len(info["volumes"])) * info["mass_kg"]
    assert s["mass_kg"] == pytest.approx(info["mass_kg"], abs=tol)
