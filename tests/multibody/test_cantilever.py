"""A flexible cantilever on a fixed base, driven at its tip interface.

The body's frame is held by a fixed joint between its root interface marker
and the ground (clamped-frame modes: the root's Bᵀφ = 0, so the frame does
not move) and a force acts at the tip interface marker. With the frame at
rest the floating-frame equations reduce exactly to the linear modal model

    M_qq q̈ + D q̇ + K q = U_tipᵀ F(t),      tip displacement = U_tip q,

which scipy's solve_ivp (Radau, rtol 1e-10) integrates independently. The
integrator (trapezoidal, ρ∞ = 1) has the relative phase error (ωh)²/12 per
radian: at h = 1e-4 s and the modes that carry the tip response (16.7 Hz
for the bar; 10.1 and 17.8 Hz for the lattice) it is ≤ 1e-5 per radian;
over the ≤ 100 rad of the runs here that is ≤ 1e-3 of the peak even if all
of the response turned at that rate (the smooth load drives mostly a
forced response, so the measured errors are 4e-5 to 1e-3), so the
tolerance is 5e-3 of the peak tip displacement and the rate is fitted.

Bodies: the lattice cantilever (tests/multibody/bodies.py) and a small steel
bar reduced by `nomo reduce` (clamped frame at the root, 4 eigenmodes and
6 static modes of the tip loads, Rayleigh damping): the second reads a
real modal data file, interface reference points and damping included.

The last tests (about 15 s: `nomo reduce` of the 15,075-DOF bar and 300
nodal steps) compare with the nodal transient reference (`nomo reference
examples/reference/transient_cantilever.toml`, 0.3 s): a 20 × 20 mm, 1 m
steel cantilever with a suddenly applied 100 N tip force, ζ = 2 % Rayleigh
damping between 15 and 100 Hz; the same bar reduced with 12 eigenmodes and
the 6 static tip modes must stay within 2 % of the nodal tip history
(measured 1.2 %, mostly from the clamp: the example fixes the root face by
Dirichlet conditions, the reduction's clamped frame its rigid fit). With the
same clamp in both (slow test) the difference falls with the modes kept to
below 1e-4.
"""
from __future__ import annotations

import math
import os
import warnings

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from multibody import FixedJoint, GeneralizedAlpha, MarkerLoad, System, ValidityMonitor, ValidityWarning, flexible_body
from reduction.modal_data import read_modal_data
from tests.conftest import ROOT, run_nomo
from tests.multibody.bodies import cantilever_data
from tests.multibody.bounds import newton_constraint_bound
from tests.tolerances import sum_bound


def ramp_and_harmonic(F0, f_hz, t_ramp):
    F0 = np.asarray(F0, dtype=float)

    def F(t):
        ramp = 0.5 * (1 - math.cos(math.pi * t / t_ramp)) if t < t_ramp else 1.0
        return F0 * ramp * (1.0 + 0.5 * math.sin(2 * math.pi * f_hz * t))
    return F


def clamped_system(data, force):
    body = flexible_body(data, "beam", damping=bool(np.any(data["/reduced/damping"])))
    sys = System([body])
    root = body.marker("root")
    sys.add_joint(FixedJoint("base", sys.ground.marker("base", root.point), root))
    tip = body.marker("tip")
    sys.add_force(MarkerLoad("drive", tip, force=force))
    return sys, body, tip


def modal_reference(data, force, t_eval):
    M, K, D = (np.asarray(data[f"/reduced/{k}"]) for k in ("mass", "stiffness", "damping"))
    U = np.asarray(data["/interfaces/tip/motion"])[0:3]
    m = M.shape[0]
    Minv = np.linalg.inv(M)

    def rhs(t, y):
        q, qd = y[:m], y[m:]
        return np.concatenate([qd, Minv @ (U.T @ force(t) - K @ q - D @ qd)])

    sol = solve_ivp(rhs, (0.0, t_eval[-1]), np.zeros(2 * m), method="Radau", rtol=1e-10, atol=1e-14,
                    t_eval=t_eval)
    assert sol.success
    return (U @ sol.y[:m]).T


def run_tip(data, force, h, T, every):
    sys, body, tip = clamped_system(data, force)
    x0 = tip.point
    res = GeneralizedAlpha(sys, h, rho_inf=1.0, output_every=every,
                           outputs={"tip": lambda st: st.marker(tip).position - x0}).run(T)
    return res, sys


def _compare(data, F0, f_hz, t_ramp, T, hs):
    force = ramp_and_harmonic(F0, f_hz, t_ramp)
    errs = []
    for h in hs:
        res, sys = run_tip(data, force, h, T, int(round(1e-3 / h)))
        ref = modal_reference(data, force, res.t)
        errs.append(np.abs(res.outputs["tip"] - ref).max() / np.abs(ref).max())
        # the base's fixed joint to the Newton tolerance (tests/multibody/bounds.py)
        g_tol = newton_constraint_bound(sys, res.x[-1:])
        assert res.max_constraint <= g_tol, f"the base moved: max |g| = {res.max_constraint:.3g}"
    return np.array(errs), res


def test_lattice_cantilever_matches_linear_modal_model():
    data = cantilever_data(6, EA=1e5, rayleigh=(0.5, 2e-4))
    hs = np.array([4e-4, 2e-4, 1e-4])
    errs, res = _compare(data, (0.0, 0.3, 0.1), 7.0, 0.05, 0.3, hs)
    p = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert errs[-1] < 5e-3, f"tip history differs by {errs[-1]:.2e} of its peak at h = 1e-4 s"
    assert 1.7 < p < 2.4, f"observed order {p:.2f} (errors {errs})"
    assert res.counters.factorizations <= 3          # a fixed frame: the iteration matrix never changes


@pytest.fixture(scope="module")
def small_bar(tmp_path_factory):
    """A 1 m steel bar (size 0.05 m mesh) reduced with a clamped root: 4 eigenmodes + 6 static tip modes."""
    folder = tmp_path_factory.mktemp("bar")
    body = folder / "bar.toml"
    body.write_text(BAR_BODY.format(size=0.05, eigen=4, alpha=3.2782, beta=5.5358e-5))
    out = folder / "bar.h5"
    run_nomo(["reduce", body, "-o", out, "--quiet"])
    return read_modal_data(str(out))


BAR_BODY = """title = "cantilever bar, clamped frame at the root"
[mesh]
builder = "bar"
params = {{ length = 1.0, width = 0.02, height = 0.02 }}
size = {size}
hex = true
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
[frame]
type = "clamped"
interface = "root"
[modes]
eigen = {eigen}
frm = ["tip"]
omega0 = 0.0
[options]
damping = {{ type = "rayleigh", alpha = {alpha}, beta = {beta} }}
"""


@pytest.mark.roundoff
def test_reduced_bar_interfaces(small_bar):
    """The clamped frame and the interface reference points of the `nomo reduce` file."""
    data = small_bar
    assert data.attr("/", "frame") == "clamped"
    body = flexible_body(data, "bar", damping=True)
    # The clamped frame interface: the rigid fit of the root face vanishes for every mode; what is left is
    # the round-off of the fit, a weighted sum over the face's nodal components whose terms are at most of
    # the size of the modes' interface motions (the tip's: 1.2e2 per unit q); an unclamped frame has root
    # motions of that size
    n_root = 3 * np.asarray(data["/interfaces/root/weights"]).size
    scale = np.abs(body.markers["tip"].motion).max()
    assert np.abs(body.markers["root"].motion).max() <= sum_bound(n_root, scale)
    # the tip face's reference point: a mean of its nodes' coordinates (≤ 1 m), exact but for rounding
    n_tip = np.asarray(data["/interfaces/tip/weights"]).size
    assert np.allclose(body.markers["tip"].point, [0.01, 0.01, 1.0], rtol=0, atol=sum_bound(n_tip, 1.0))


def test_reduced_bar_matches_linear_modal_model(small_bar):
    """The same comparison on a `nomo reduce` file (interface points, damping and shapes as written there)."""
    data = small_bar
    assert data.attr("/", "frame") == "clamped"
    hs = np.array([4e-4, 2e-4, 1e-4])
    errs, res = _compare(data, (0.0, 20.0, 5.0), 30.0, 0.02, 0.2, hs)
    assert errs[-1] < 5e-3, f"tip history differs by {errs[-1]:.2e} of its peak at h = 1e-4 s"
    p = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.7 < p < 2.4, f"observed order {p:.2f} (errors {errs})"


def test_reduced_bar_buckling_factor_is_eulers(tmp_path):
    """`nomo reduce` with geometric_stiffness = true: an axial tip compression P = 0.3 P_E gives the validity
    monitor's load factor 1/μ (K + μ K_geo(L) singular, L = the tip load) ≈ P / P_E, P_E = π²EI/(4L²) of the
    clamped-free bar (6,909 N); the 0.05 m mesh's FE buckling load lies within 1 % of it (a modelling
    tolerance: shear flexibility lowers the load by P_E/κGA = 2.6e-4, and the 20 elements along the bar and the
    4 + 6 modes of the reduction change it by less; measured 5e-6). At 0.6 P_E the monitor warns (loads above
    half the buckling load), with geometric stiffening on or off."""
    body_file = tmp_path / "bar.toml"
    body_file.write_text(BAR_BODY.format(size=0.05, eigen=4, alpha=3.2782, beta=5.5358e-5).replace(
        "[options]", "[options]\ngeometric_stiffness = true"))
    run_nomo(["reduce", body_file, "-o", tmp_path / "bar.h5", "--quiet"])
    data = read_modal_data(str(tmp_path / "bar.h5"))
    assert "tip.Fz" in data.geometric_stiffness_cases and "omega_xx" in data.geometric_stiffness_cases
    P_E = math.pi ** 2 * 210e9 * (0.02 ** 4 / 12) / (4 * 1.0 ** 2)
    for fraction, on in ((0.3, True), (0.6, False)):
        body = flexible_body(data, "bar", damping=True, geometric_stiffening=on)
        sys = System([body])
        root, tip = body.marker("root"), body.marker("tip")
        sys.add_joint(FixedJoint("base", sys.ground.marker("base", root.point), root))
        sys.add_force(MarkerLoad("P", tip, force=(0.0, 0.0, -fraction * P_E)))
        mon = ValidityMonitor(every=5)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ValidityWarning)
            GeneralizedAlpha(sys, 1e-3, monitor=mon).run(0.02)
        factor = mon.maxima["bar"]["load_factor"]
        assert abs(factor / fraction - 1) < 0.01, f"load factor {factor:.4f} at P = {fraction} P_E"
        warned = [str(w.message) for w in caught if issubclass(w.category, ValidityWarning)]
        assert bool(warned) == (fraction > 0.5), warned
        if warned:
            assert "geometric stiffening is off" in warned[0]


@pytest.fixture(scope="module")
def full_bar(tmp_path_factory):
    """The bar of examples/reference/transient_cantilever.toml (size 0.01 hexahedra, 15,075 DOFs) reduced with a
    clamped root: 12 eigenmodes + 6 static tip modes, the reference's Rayleigh pair."""
    zeta, f1, f2 = 0.02, 15.0, 100.0
    w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
    alpha, beta = 2 * zeta * w1 * w2 / (w1 + w2), 2 * zeta / (w1 + w2)     # reference.analyses.transient.options
    folder = tmp_path_factory.mktemp("full_bar")
    body = folder / "bar.toml"
    body.write_text(BAR_BODY.format(size=0.01, eigen=12, alpha=repr(alpha), beta=repr(beta)))
    run_nomo(["reduce", body, "-o", folder / "bar.h5", "--quiet"])
    return read_modal_data(str(folder / "bar.h5"))


def _nodal_reference(case_text: str, folder):
    case = folder / "case.toml"
    case.write_text(case_text)
    out = folder / "reference.h5"
    run_nomo(["reference", case, "-o", out, "--set", "analysis.t_end=0.3", "--set", "analysis.field_every=100000",
              "--quiet"])
    with h5py.File(out, "r") as f:
        return f["steps/time"][()], f["interfaces/tip/u"][()]


def _tip_error(data, modes, t_ref, u_ref):
    """Max |u_y − u_y,ref| / max |u_y,ref| of the modal model with ``modes`` under the reference's load and step."""
    body = flexible_body(data, "bar", modes=modes, damping=True)
    sys = System([body])
    root, tip = body.marker("root"), body.marker("tip")
    sys.add_joint(FixedJoint("base", sys.ground.marker("base", root.point), root))
    sys.add_force(MarkerLoad("F", tip, force=(0.0, 100.0, 0.0)))
    x0 = tip.point
    # the reference's step and scheme: Newmark average acceleration = generalised-α with ρ∞ = 1
    res = GeneralizedAlpha(sys, 1e-3, rho_inf=1.0, outputs={"tip": lambda st: st.marker(tip).position - x0}).run(
        t_ref[-1])
    # the same grid n·1e-3 s (each side's times a few ulps from it; a step off would be 1e-3 s)
    assert np.allclose(res.t, t_ref, rtol=0, atol=1e-9)
    u = res.outputs["tip"][:, 1]
    return float(np.abs(u - u_ref[:, 1]).max() / np.abs(u_ref[:, 1]).max())


EXAMPLE = os.path.join(ROOT, "examples", "reference", "transient_cantilever.toml")


def test_within_two_percent_of_the_nodal_transient_reference(full_bar, tmp_path):
    """The issue's criterion: the example as written (root face clamped by Dirichlet conditions) vs the modal
    model (the reduction clamps the root's rigid fit, Bᵀu = 0, which lets the face warp: about 1 % of the
    history, the rest of the difference)."""
    with open(EXAMPLE) as fh:
        t_ref, u_ref = _nodal_reference(fh.read(), tmp_path)
    err = _tip_error(full_bar, None, t_ref, u_ref)
    assert err < 0.02, f"tip displacement differs from the nodal reference by {100 * err:.2f} % of its peak"


@pytest.mark.slow
def test_modal_model_converges_to_the_nodal_reference(full_bar, tmp_path):
    """With the same clamp as the reduction's frame (kind = "interface") the nodal and modal models differ only
    by the modes left out: 2 eigenmodes 2.7 %, 4 eigenmodes 0.4 %, 12 eigenmodes 0.03 %, + 6 static < 0.01 %."""
    with open(EXAMPLE) as fh:
        text = fh.read()
    assert 'kind = "dirichlet"' in text
    t_ref, u_ref = _nodal_reference(text.replace('kind = "dirichlet"', 'kind = "interface"'), tmp_path)
    errs = {n: _tip_error(full_bar, modes, t_ref, u_ref)
            for n, modes in (("2 eigen", 2), ("4 eigen", 4), ("12 eigen", 12), ("12 eigen + 6 static", None))}
    assert errs["2 eigen"] > errs["4 eigen"] > errs["12 eigen"] > errs["12 eigen + 6 static"], errs
    assert errs["4 eigen"] < 0.01 and errs["12 eigen + 6 static"] < 1e-3, errs
