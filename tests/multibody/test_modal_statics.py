"""The modal static solve (multibody/statics.py) against the nodal Galerkin projection and statics.

Body: a 0.4 x 0.08 x 0.05 m steel bar reduced to 8 free-free eigenmodes and the 6 inertia-relief
static modes of its tip (Buckens frame). Case: the root interface's motion held in all six
components (a statically determinate support), a general force and moment at the tip.

Two independent references:
* the same Galerkin problem built from the nodal matrices: the six rigid modes and the body's modes
  projected onto the nodal K, the tip load B·F and the root's constraint columns
  (reduction.quality.reduced_response) — the modal solve must give its tip motion from the modal
  data file alone;
* statics: the root's reactions of a determinate support are −F and −(M + (p_tip − p_root) × F),
  whatever the modes.
"""
from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError, NumericalError
from multibody.statics import modal_static
from reduction.body_file import load_body_file
from reduction.eigenmodes import rigid_body_modes
from reduction.quality import reduced_response
from reduction.reduce_body import reduce_body
from reference.case import load_case
from reference.model import with_case
from tests.bar_inputs import BAR_MESH
from tests.tolerances import EPS, SAFETY, gamma, solve_bound

MESH = BAR_MESH
BODY = 'title = "statics bar"\n' + MESH + '[modes]\neigen = 8\nfrm = ["tip"]\nomega0 = 0.0\n'
F, MOMENT = np.array([30.0, 100.0, -50.0]), np.array([2.0, 0.0, 1.0])
CASE = MESH + f"""
[[supports]]
interface = "root"
kind = "interface"
[[loads]]
interface = "tip"
force = {F.tolist()}
moment = {MOMENT.tolist()}
[analysis]
type = "linear_static"
"""


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    folder = tmp_path_factory.mktemp("statics")
    (folder / "body.toml").write_text(BODY)
    (folder / "case.toml").write_text(CASE)
    r = reduce_body(load_body_file(str(folder / "body.toml")), MPI.COMM_WORLD)
    return r, load_case(str(folder / "case.toml")), folder


@pytest.mark.roundoff
def test_the_modal_solve_is_the_nodal_galerkin_solution(reduced):
    r, case, _ = reduced
    got = modal_static(r.data, case.supports, case.loads, source="case")
    m = with_case(r.model, case)
    modes = rigid_body_modes(m.M, m.eb.owned_node_coordinates()).concat(r.modes)
    _, u, _ = reduced_response(modes, m.K, m.M, m.load_vector(), constraints=m.constraint_vecs)
    ref = m.interfaces["tip"].motion(u)
    # Both solve one Galerkin problem; they differ by the round-off of its inputs. The file's K̃ = ΦᵀKΦ and the
    # test's projection are N-term sums of (Kφ_i)·φ_j: entry error ≤ γ_N ‖Kφ_i‖‖φ_j‖ (Higham §3.1; ‖Kφ‖ is
    # moderate for eigen- and static modes, no ‖K‖ enters), hence a relative perturbation ε_K = ‖E‖/‖K̃‖ of
    # the reduced stiffness, amplified by its condition number κ(K̃) on the elastic space (Higham §7.1), each
    # path once: 2·κ·ε_K·SAFETY, plus the solves' own κ·BACKWARD. The interface rows Bᵀφ are patch sums (a
    # few hundred terms), far smaller. A wrong rigid block, load point or sign changes the motion by O(1).
    Kphi = []
    for v in r.modes.vectors:
        y = m.K.createVecLeft()
        m.K.mult(v, y)
        Kphi.append(y.norm())
    phi = np.array([v.norm() for v in r.modes.vectors])
    Kt = np.asarray(r.data.datasets["/reduced/stiffness"])
    E = gamma(m.eb.n_dofs) * np.outer(Kphi, phi)
    kappa = np.linalg.cond(Kt)
    rel = 2 * SAFETY * kappa * np.linalg.norm(E, 2) / np.linalg.norm(Kt, 2) + 2 * solve_bound(kappa * got.cond)
    # Translations (m) and rotations (rad) compared each in their own unit, relative to their largest component.
    for sl in (slice(0, 3), slice(3, 6)):
        err = np.abs(got.motions["tip"][sl] - ref[sl]).max() / np.abs(ref[sl]).max()
        print("modal vs galerkin", err, "bound", rel)
        assert err <= rel, (sl, err, rel)


@pytest.mark.roundoff
def test_the_reactions_of_a_determinate_support_are_statics(reduced):
    r, case, _ = reduced
    got = modal_static(r.data, case.supports, case.loads, source="case")
    p_root = np.asarray(r.data.attrs["/interfaces/root"]["point"])
    p_tip = np.asarray(r.data.attrs["/interfaces/tip"]["point"])
    expected = np.concatenate([-F, -(MOMENT + np.cross(p_tip - p_root, F))])
    reactions = np.array([v for _, _, v in got.reactions])
    assert [c for _, c, _ in got.reactions] == ["ux", "uy", "uz", "rx", "ry", "rz"]
    # λ comes out of the KKT solve (condition number got.cond, computed), relative to the load scale:
    # κ·BACKWARD·SAFETY of |F| + L|F| + |M|; statics fixes it independently of every mode.
    scale = np.abs(F).sum() * (1 + np.linalg.norm(p_tip - p_root)) + np.abs(MOMENT).sum()
    assert np.abs(reactions - expected).max() <= SAFETY * solve_bound(got.cond, scale) + 10 * EPS * scale


def test_a_dirichlet_support_has_no_modal_counterpart(reduced):
    r, _, folder = reduced
    (folder / "dirichlet.toml").write_text(CASE.replace('kind = "interface"', 'kind = "dirichlet"'))
    case = load_case(str(folder / "dirichlet.toml"))
    with pytest.raises(InputError, match='kind = "interface"'):
        modal_static(r.data, case.supports, case.loads, source="dirichlet.toml")


def test_a_mechanism_is_named(reduced):
    r, _, folder = reduced
    (folder / "mechanism.toml").write_text(CASE.replace('kind = "interface"',
                                                        'kind = "interface"\ncomponents = ["ux", "uy", "uz"]'))
    case = load_case(str(folder / "mechanism.toml"))
    with pytest.raises(NumericalError, match="mechanism"):
        modal_static(r.data, case.supports, case.loads, source="mechanism.toml")
