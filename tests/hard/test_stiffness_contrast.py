"""Hard case 6: a stiffness contrast of 10⁴ (aluminium brackets on a soft core).

Difficulty: the solar-array panel's aluminium hinge brackets (E = 70 GPa) on a sandwich core
softened to E = 7 MPa: K mixes entries 10⁴ apart, so its condition number grows by about that
factor; direct solves and shift-invert eigen solves must still converge and their residuals
must say how well.

Stable behaviour: the eigen solve of the free panel converges with every relative residual
below reduction.eigen's 1e-6 limit; its frequencies obey the min–max bounds that follow from
the Loewner order of the two stiffness matrices (independent of any solver): with s = 7e6/5e9,
s·K_ref ≤ K_soft ≤ K_ref (the core scaled by s, the brackets kept), so √s·f_ref,i ≤ f_soft,i ≤
f_ref,i mode by mode; the static solve of the panel held at two brackets reports its residual
‖Ku + Cλ − f‖/‖f‖, within the backward-error bound β‖K‖‖u‖/‖f‖ of a direct solve.

Mesh: the panel at size 0.2 m, order 1 (1,128 nodes), degree 2.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshes import registry
from meshes.options import MeshOptions
from reduction.eigen import RESIDUAL_LIMIT
from reduction.modal_analysis import modal_analysis
from reference.analyses import linear_static
from reference.body_mesh import from_gmsh_model
from reference.case import load_case
from reference.materials import material
from reference.model import build_model
from tests.tolerances import BACKWARD, SAFETY

SOFT = "E=7e6,nu=0.3,rho=120"
S = 7e6 / 5e9


@pytest.fixture(scope="module")
def panel():
    return from_gmsh_model(MPI.COMM_WORLD, lambda g: registry.build("panel", MeshOptions(size=0.2, order=1), {}),
                           source="panel")


def test_eigen_solve_converges_and_obeys_the_min_max_bounds(panel):
    ref = modal_analysis(panel, n=4, degree=2)
    soft = modal_analysis(panel, n=4, degree=2, materials={"panel_sandwich": material(SOFT)})
    for ma in (ref, soft):
        assert ma.rigid_modes == 6
        assert ma.result.residuals.max() <= RESIDUAL_LIMIT
    f_ref, f_soft = ref.frequencies_hz[:4], soft.frequencies_hz[:4]
    # The bounds are exact for the discrete problems; 1e-6 relative covers the eigen solves' accuracy.
    assert np.all(f_soft <= f_ref * (1 + 1e-6))
    assert np.all(f_soft >= math.sqrt(S) * f_ref * (1 - 1e-6))
    # And the contrast is real: the soft core lowers every frequency by more than 5×.
    assert np.all(f_soft < f_ref / 5)


def test_static_solve_reports_a_residual_within_its_backward_error(tmp_path, panel):
    case = tmp_path / "soft.toml"
    case.write_text(f"""title = "soft core"
[mesh]
builder = "panel"
size = 0.2
order = 1
[materials]
panel_sandwich = "{SOFT}"
[interfaces.hinge_y0_a]
[interfaces.hinge_y0_b]
[interfaces.centre]
[[supports]]
interface = "hinge_y0_a"
kind = "dirichlet"
[[supports]]
interface = "hinge_y0_b"
[[loads]]
interface = "centre"
force = [0.0, 0.0, 10.0]
[analysis]
type = "linear_static"
""")
    model = build_model(load_case(str(case)), MPI.COMM_WORLD)
    res = linear_static.run(model)
    f = model.load_vector()
    u, _ = linear_static.solve(model, f)
    bound = SAFETY * BACKWARD * model.K.norm(PETSc.NormType.INFINITY) * u.norm() / f.norm()
    assert 0 < res.summary["residual"] <= bound, (res.summary["residual"], bound)
