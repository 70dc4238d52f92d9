"""The Exudyn export against Exudyn itself.

Three independent checks (Exudyn 1.13, optional: skipped where it is not
importable, e.g. in the Debian 13 chroot without a venv):

1. Exudyn's own ObjectFFRFreducedOrderInterface, built from our M and K
   (scipy CSR) and mode basis through exudyn.FEM.FEMinterface, computes every
   field the exporter writes: they agree to rounding — both are sums of the same
   products in another order, each entry within the round-off bound of its Gram
   product (tests/reduction/scales.py: integral_bound, gram_bound).
2. Our .npz loaded by Exudyn as a free-floating body: its linearised
   system at rest has six zero eigenvalues and our frequencies (Buckens
   frame: no rigid/elastic coupling) — dense eigensolvers on both sides, so the
   agreement is rounding: the dense solver's BACKWARD·(‖K‖ + λ‖M‖)‖M⁻¹‖ (Golub &
   Van Loan §8.7.2) on Exudyn's own linearised matrices, and our reduction's.
3. Clamped-frame modes couple to the rigid motion (ΦtᵀMΨ, x̃ᵀMΨ ≠ 0). The
   free-floating body's frequencies are then the Rayleigh–Ritz values of the
   full model on span{rigid modes, clamped modes}, which we compute from K
   and M directly: agreement to the same round-off checks the coupling terms
   Exudyn reads (a coupling left out moves them by 1e-2 and more).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from mpi4py import MPI

from core.errors import InputError
from reduction.body_file import parse_body_file
from reduction.eigenmodes import rigid_body_modes
from reduction.exudyn_export import exudyn_fields, write_exudyn_npz
from reduction.modal_data import ModalData
from reduction.modeset import ModeSet
from reduction.reduce_body import reduce_body
from tests.reduction.scales import gram_bound, integral_bound, node_max, orthonormal_set_bounds
from tests.tolerances import BACKWARD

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
    return reduce_body(_body({"type": "buckens"}), MPI.COMM_WORLD)


@pytest.fixture(scope="module")
def clamped():
    return reduce_body(_body({"type": "clamped", "interface": "root"}), MPI.COMM_WORLD)


def _field_bounds(result) -> dict:
    """Round-off bound of every field of exudyn_fields, entry by entry, for one computation of it.

    Each M-field is a Gram entry ∫ρ u·v of two columns among Φ_t (node size 1), x̃ (<= R = max|x|),
    Φ and Ψ̃ (<= max|φ_j|): integral_bound (no quadrature: the same assembled M on both sides);
    ΦᵀKΦ: gram_bound; chiU = Φ_tᵀMx/m: its first-moment bound plus |chiU| times the mass bound, over m.
    """
    data, M, K = result.data, result.model.M, result.model.K
    mass = float(data["/invariants/mass"])
    x = np.asarray(data["/mesh/node_coordinates"], dtype=float)
    R = float(np.linalg.norm(x, axis=1).max())
    pmax = np.array([node_max(v) for v in result.modes.vectors])
    pt = np.repeat(pmax, 3)

    def b(rows, cols):
        return integral_bound(M, mass, 1.0, 1.0, assembly=False) * np.outer(rows, cols)

    one, r3 = np.ones(3), np.full(3, R)
    chi = np.asarray(data["/invariants/nodal_first_moment"]) / mass
    b_chi = (b(one, r3)[0, 0] + np.abs(chi) * b(one, one)[0, 0]) / mass
    return {"massMatrixReduced": b(pmax, pmax), "stiffnessMatrixReduced": gram_bound(K, result.modes.vectors,
                                                                                     result.modes.vectors),
            "inertiaLocal": b(r3, r3), "Mtt": b(one, one), "totalMass": b(one, one)[0, 0], "chiU": b_chi,
            "chiUtilde": np.abs(np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]])) * np.max(b_chi),
            "mPsiTildePsi": b(pt, pmax), "mPsiTildePsiTilde": b(pt, pt), "mPhitTPsi": b(one, pmax),
            "mPhitTPsiTilde": b(one, pt), "mXRefTildePsi": b(r3, pmax), "mXRefTildePsiTilde": b(r3, pt)}


def _dense_eig_error(K, M, lam):
    """Absolute round-off of eigenvalues lam of the small dense pencil (K, M) by Cholesky + symmetric QR:
    BACKWARD·(‖K‖ + λ‖M‖)·‖M⁻¹‖ (Golub & Van Loan §8.7.2), 2-norms."""
    m_eig = np.linalg.eigvalsh(0.5 * (M + M.T))
    return BACKWARD * (np.linalg.norm(K, 2) + np.abs(lam) * m_eig.max()) / m_eig.min()


def _csr(A):
    ai, aj, av = A.getValuesCSR()
    n = A.getSize()[0]
    return sp.csr_matrix((av, aj, ai), shape=(n, n))


@pytest.mark.roundoff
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
    # xRef is a copy of the node coordinates (bitwise); every other field two computations of the same
    # Gram products: within twice its _field_bounds entry by entry — the Buckens couplings, which vanish,
    # on the same absolute scale as the others (a coupling of the wrong sign or index is off by O(1)).
    assert np.array_equal(np.asarray(ours["xRef"], dtype=float), np.asarray(theirs["xRef"], dtype=float))
    bounds = _field_bounds(buckens)
    for key, bound in bounds.items():
        a, b = np.asarray(ours[key], dtype=float), np.asarray(theirs[key], dtype=float)
        assert a.shape == b.shape, (key, a.shape, b.shape)
        assert np.all(np.abs(a - b) <= 2 * bound), (key, (np.abs(a - b) / (2 * bound)).max())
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
    # The same linearised system, projected the same way, for the dense solver's round-off bound.
    Mn, Kn = mbs.ComputeLinearizedSystem(projectIntoConstraintNullspace=True)[:2]
    return np.sort(np.sqrt(np.abs(ev)) / (2 * np.pi)), cms, (np.asarray(Kn), np.asarray(Mn))


@pytest.mark.roundoff
def test_free_floating_exudyn_body_has_our_frequencies(buckens, tmp_path):
    path = write_exudyn_npz(buckens.data, str(tmp_path / "bar.npz"))
    f, cms, (Kn, Mn) = _exudyn_frequencies(path)
    ours = buckens.data.frequencies_hz
    # Exudyn's totalMass is our nodal tᵀMt, the file's /invariants/mass the UFL ∫ρ: each within
    # integral_bound (quadrature included) of the exact mass.
    M, mass = buckens.model.M, float(buckens.data["/invariants/mass"])
    assert cms.totalMass == pytest.approx(mass, rel=2 * integral_bound(M, mass, 1.0, 1.0) / mass, abs=0)
    assert f.shape == (6 + len(ours),)
    # Rigid motions: zero eigenvalues, computed as BACKWARD‖K‖‖M⁻¹‖ at most (_dense_eig_error at λ = 0):
    # frequencies of √ of that — ~1e-5 of the first elastic one; a stiffness acting on the rigid
    # coordinates would give them a frequency of its own size.
    lam = (2 * np.pi * f) ** 2
    assert np.all(lam[:6] <= _dense_eig_error(Kn, Mn, 0.0)), (lam[:6], _dense_eig_error(Kn, Mn, 0.0))
    # Elastic: Exudyn's dense solve (_dense_eig_error with its matrices) and our reduction's own
    # round-off, Weyl on its M-orthonormal, K-diagonal basis: |δλ_i| <= ‖Kb‖ + λ_i‖Mb‖
    # (scales.orthonormal_set_bounds); the rigid–elastic couplings (round-off in the Buckens frame)
    # move them to second order only. Half of it for a frequency: ~1e-9.
    w2 = (2 * np.pi * ours) ** 2
    Mb, Kb = orthonormal_set_bounds(buckens.model.K, M, buckens.modes, mass,
                                    buckens.modes.provenance.get("eigen", {}).get("max_residual", 0.0))
    d_lam = _dense_eig_error(Kn, Mn, w2) + np.linalg.norm(Kb) + w2 * np.linalg.norm(Mb)
    rel = np.abs(f[6:] / ours - 1)
    assert np.all(rel <= 0.5 * d_lam / w2), (rel, 0.5 * d_lam / w2)


@pytest.mark.roundoff
def test_clamped_frame_couplings_reproduce_rayleigh_ritz(clamped, tmp_path):
    path = write_exudyn_npz(clamped.data, str(tmp_path / "clamped.npz"))
    f, _, (Kn, Mn) = _exudyn_frequencies(path)
    model, modes = clamped.model, clamped.modes
    assert np.abs(clamped.data["/invariants/translational_coupling"]).max() > 1e-2  # coupled: not vacuous
    rigid = rigid_body_modes(model.M, model.eb.owned_node_coordinates())
    basis = ModeSet(rigid.vectors + modes.vectors, ("rigid",) * 6 + modes.kinds,
                    np.r_[np.zeros(6), modes.frequencies_hz], rigid.generators + modes.generators)
    Kp, Mp = basis.project(model.K), basis.project(model.M)
    lam = scipy.linalg.eigh(Kp, Mp, eigvals_only=True)
    ritz = np.sqrt(np.abs(lam[6:])) / (2 * np.pi)
    # Both are the Ritz values of one exact pencil in two coordinate systems. Each side: its dense solve
    # (_dense_eig_error, with its own matrices) and the rounding of its matrices' entries as a backward
    # error of the pencil, (‖δK‖ + λ‖δM‖)‖M⁻¹‖: ours the Gram bounds of Kp, Mp; Exudyn's the fields'
    # (_field_bounds), taken relative to the fields' size and applied to its ‖Kn‖, ‖Mn‖.
    mass = float(clamped.data["/invariants/mass"])
    pmax = np.array([node_max(v) for v in basis.vectors])
    dK = np.linalg.norm(gram_bound(model.K, basis.vectors, basis.vectors))
    dM = np.linalg.norm(integral_bound(model.M, mass, 1.0, 1.0, assembly=False) * np.outer(pmax, pmax))
    m_min = np.linalg.eigvalsh(Mp).min()
    fb = _field_bounds(clamped)
    fields = exudyn_fields(clamped.data)
    eta_m = max((np.asarray(fb[k]) / np.abs(np.asarray(fields[k])).max()).max()
                for k in fb if k != "stiffnessMatrixReduced")
    eta_k = (fb["stiffnessMatrixReduced"] / np.abs(fields["stiffnessMatrixReduced"]).max()).max()
    w2 = lam[6:]
    mn_eig = np.linalg.eigvalsh(0.5 * (Mn + Mn.T))
    d_lam = (_dense_eig_error(Kp, Mp, w2) + (dK + w2 * dM) / m_min + _dense_eig_error(Kn, Mn, w2)
             + (eta_k * np.linalg.norm(Kn, 2) + w2 * eta_m * mn_eig.max()) / mn_eig.min())
    rel = np.abs(f[6:] / ritz - 1)
    assert np.all(rel <= 0.5 * d_lam / w2), (rel, 0.5 * d_lam / w2)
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
