"""The Exudyn export against Exudyn itself.

Three independent checks (Exudyn 1.13, optional: skipped where it is not
importable, e.g. in the Debian 13 chroot without a venv):

1. Exudyn's own ObjectFFRFreducedOrderInterface, built from our M and K
   (scipy CSR) and mode basis through exudyn.FEM.FEMinterface, computes every
   field the exporter writes: they agree to rounding (1e-12 of each field's
   largest entry; both are sums of the same products in another order).
2. Our .npz loaded by Exudyn as a free-floating body: its linearised
   system at rest has six zero eigenvalues and our frequencies (Buckens
   frame: no rigid/elastic coupling), to 1e-8 relative — dense eigensolvers
   on both sides, so the agreement is rounding, far below 1e-8.
3. Clamped-frame modes couple to the rigid motion (ΦtᵀMΨ, x̃ᵀMΨ ≠ 0). The
   free-floating body's frequencies are then the Rayleigh–Ritz values of the
   full model on span{rigid modes, clamped modes}, which we compute from K
   and M directly: agreement to 1e-8 checks the coupling terms Exudyn reads.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from mpi4py import MPI

from meshes.errors import InputError
from reduction.body_file import parse_body_file
from reduction.eigenmodes import rigid_body_modes
from reduction.exudyn_export import exudyn_fields, write_exudyn_npz
from reduction.modal_data import ModalData
from reduction.modeset import ModeSet
from reduction.reduce_body import reduce_body

pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="Exudyn runs serially")


def _exudyn():
    try:
        import exudyn  # noqa: F401
        import exudyn.FEM  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"Exudyn is not importable ({exc}); it is the optional `bench` extra: "
                    ".venv/bin/pip install exudyn (make setup does where PyPI is reachable)")
    return exudyn


def _body(frame: dict):
    raw = {
        "title": "exudyn test bar",
        "mesh": {"builder": "bar", "params": {"length": 0.4, "width": 0.08, "height": 0.05}, "size": 0.025,
                 "hex": True, "order": 1},
        "materials": {"steel": "E=210e9,nu=0.3,rho=7850"},
        "interfaces": {"root": {"surface": "end0"}, "tip": {"surface": "end1", "carries": "forces"}},
        "frame": frame,
        "modes": {"eigen": 4, "frm": "all-interfaces", "omega0": "half-first"},
        "options": {"mode_shapes": True},
    }
    return parse_body_file(raw, source="bar.toml")


@pytest.fixture(scope="module")
def buckens():
    return reduce_body(_body({"type": "buckens"}))


@pytest.fixture(scope="module")
def clamped():
    return reduce_body(_body({"type": "clamped", "interface": "root"}))


def _csr(A):
    ai, aj, av = A.getValuesCSR()
    n = A.getSize()[0]
    return sp.csr_matrix((av, aj, ai), shape=(n, n))


def test_fields_match_exudyn_computing_them_from_our_matrices(buckens):
    _exudyn()
    from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface

    ours = exudyn_fields(buckens.data)
    fem = FEMinterface()
    fem.nodes = {"Position": buckens.data["/mesh/node_coordinates"]}
    fem.massMatrix = _csr(buckens.model.M)
    fem.stiffnessMatrix = _csr(buckens.model.K)
    freqs = buckens.data.frequencies_hz
    fem.modeBasis = {"matrix": ours["modeBasis"], "type": "NormalModes"}
    fem.eigenValues = (2 * np.pi * freqs) ** 2
    theirs = ObjectFFRFreducedOrderInterface(fem, roundMassMatrix=0, roundStiffnessMatrix=0).GetDictionary()
    for key in ("massMatrixReduced", "stiffnessMatrixReduced", "xRef", "inertiaLocal", "Mtt", "totalMass", "chiU",
                "chiUtilde", "mPsiTildePsi", "mPsiTildePsiTilde", "mPhitTPsi", "mPhitTPsiTilde", "mXRefTildePsi",
                "mXRefTildePsiTilde"):
        a, b = np.asarray(ours[key], dtype=float), np.asarray(theirs[key], dtype=float)
        assert a.shape == b.shape, (key, a.shape, b.shape)
        scale = max(np.abs(b).max(), 1e-300)
        # Buckens modes: Φ_tᵀMΨ, Φ_tᵀMΨ̃ and x̃ᵀMΨ vanish (~1e-16): compare those on their Cauchy–Schwarz
        # bound for M-normalised modes, √m (kg^½) and √(tr x̃ᵀMx̃) (kg^½·m).
        if key in ("mPhitTPsi", "mPhitTPsiTilde", "mXRefTildePsi"):
            scale = max(np.sqrt(ours["totalMass"]), np.sqrt(np.trace(ours["inertiaLocal"])))
        assert np.abs(a - b).max() <= 1e-12 * scale, (key, np.abs(a - b).max() / scale)
    assert list(ours["infoList"]) == [len(freqs), buckens.data.n_nodes, 3, 4, 7, 7 + len(freqs)]


def _exudyn_frequencies(path):
    exu = _exudyn()
    from exudyn.FEM import ObjectFFRFreducedOrderInterface

    cms = ObjectFFRFreducedOrderInterface()
    cms.LoadFromFile(str(path))
    mbs = exu.SystemContainer().AddSystem()
    cms.AddObjectFFRFreducedOrderWithUserFunctions(exu, mbs, gravity=[0, 0, 0])
    mbs.Assemble()
    ev, _ = mbs.ComputeODE2Eigenvalues()  # Euler-parameter constraint projected out (SVD)
    return np.sort(np.sqrt(np.abs(ev)) / (2 * np.pi)), cms


def test_free_floating_exudyn_body_has_our_frequencies(buckens, tmp_path):
    path = write_exudyn_npz(buckens.data, str(tmp_path / "bar.npz"))
    f, cms = _exudyn_frequencies(path)
    ours = buckens.data.frequencies_hz
    assert cms.totalMass == pytest.approx(buckens.data["/invariants/mass"], rel=1e-12)
    assert f.shape == (6 + len(ours),)
    assert np.all(f[:6] < 1e-6 * ours[0]), f[:6]
    assert np.max(np.abs(f[6:] / ours - 1)) < 1e-8, f[6:] / ours - 1


def test_clamped_frame_couplings_reproduce_rayleigh_ritz(clamped, tmp_path):
    path = write_exudyn_npz(clamped.data, str(tmp_path / "clamped.npz"))
    f, _ = _exudyn_frequencies(path)
    model, modes = clamped.model, clamped.modes
    assert np.abs(clamped.data["/invariants/translational_coupling"]).max() > 1e-2  # coupled: not vacuous
    rigid = rigid_body_modes(model.M, model.eb.owned_node_coordinates())
    basis = ModeSet(rigid.vectors + modes.vectors, ("rigid",) * 6 + modes.kinds,
                    np.r_[np.zeros(6), modes.frequencies_hz], rigid.generators + modes.generators)
    lam = scipy.linalg.eigh(basis.project(model.K), basis.project(model.M), eigvals_only=True)
    ritz = np.sqrt(np.abs(lam[6:])) / (2 * np.pi)
    assert np.max(np.abs(f[6:] / ritz - 1)) < 1e-8, f[6:] / ritz - 1
    # ... which are not the clamped frequencies (the coupling matters).
    assert np.max(np.abs(ritz / clamped.data.frequencies_hz - 1)) > 1e-2


def test_export_needs_full_shapes_and_no_rigid_modes(buckens):
    ds = {k: v for k, v in buckens.data.datasets.items() if k != "/modes/shapes"}
    with pytest.raises(InputError, match="mode_shapes = true"):
        exudyn_fields(ModalData(ds, buckens.data.attrs, source="x.h5"))
    ds = dict(buckens.data.datasets)
    kinds = ds["/modes/kinds"].copy()
    kinds[0] = "rigid"
    ds["/modes/kinds"] = kinds
    with pytest.raises(InputError, match="rigid-body modes"):
        exudyn_fields(ModalData(ds, buckens.data.attrs, source="x.h5"))
    with pytest.raises(InputError, match=r"\.npz"):
        write_exudyn_npz(buckens.data, "bar.np")
