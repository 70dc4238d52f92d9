"""The modal data file: bit-for-bit round trip, schema checks with their messages, atomic writes."""
from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from core.errors import InputError
from reduction.body_file import parse_body_file
from reduction.modal_data import OPTIONAL, REQUIRED, SCHEMA, ModalData, read_modal_data, write_modal_data
from reduction.reduce_body import reduce_body
from tests.tolerances import EPS, gamma

pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="the file is written by one rank")


def _size(symbol, m, n, c):
    if isinstance(symbol, int):
        return symbol
    sizes = {"m": m, "n": n, "c": c}
    return int(symbol[:-1]) * sizes[symbol[-1]] if symbol[0].isdigit() else sizes[symbol]


def synthetic(m=3, n=5, c=4) -> ModalData:
    """Every required and optional dataset with random values of the schema's shapes, attrs of every type."""
    rng = np.random.default_rng(7)
    ds = {}
    for p, shape in {**REQUIRED, **OPTIONAL}.items():
        ds[p] = rng.standard_normal(tuple(_size(s, m, n, c) for s in shape))
    ds["/modes/kinds"] = np.array(["eigen", "eigen", "frm"])
    ds["/modes/generators"] = np.array(["eigen 1", "eigen 2", "frm ω̄ 1 of 1"])
    ds["/interfaces/tip/motion"] = rng.standard_normal((6, m))
    ds["/interfaces/tip/nodes"] = np.array([4, 0, 2], dtype=np.int64)
    ds["/interfaces/tip/weights"] = np.array([0.25, 0.5, 0.25])
    ds["/geometric_stiffness/tip.Fz"] = rng.standard_normal((m, m))
    attrs = {
        "/": {"schema": SCHEMA, "title": "synthetic ü", "frame": "buckens", "normalisation": "mass",
              "dof_ordering": "node-major", "n_nodes": n, "n_dofs": 3 * n, "n_modes": m, "flag": True,
              "scale": 1.5e-3},
        "/interfaces/tip": {"point": np.array([0.0, 0.1, 2.0]), "carries": "forces"},
        "/reduced/damping": {"model": "rayleigh", "alpha": 0.1, "beta": 1e-5},
        "/provenance": {"versions_json": json.dumps({"dolfinx": "0.5.2"}), "ranks": 2},
    }
    return ModalData(ds, attrs)


def _same(a: ModalData, b: ModalData):
    assert set(a.datasets) == set(b.datasets)
    for p, x in a.datasets.items():
        y = b.datasets[p]
        assert np.asarray(x).dtype == np.asarray(y).dtype, p
        assert np.array_equal(x, y), p
    assert set(a.attrs) == set(b.attrs)
    for g, d in a.attrs.items():
        assert set(d) == set(b.attrs[g]), g
        for k, v in d.items():
            w = b.attrs[g][k]
            if isinstance(v, np.ndarray):
                assert v.dtype == w.dtype and np.array_equal(v, w), (g, k)
            else:
                assert type(v) is type(w) and v == w, (g, k, v, w)


def test_round_trip_is_bit_for_bit(tmp_path):
    data = synthetic()
    path = tmp_path / "body.h5"
    write_modal_data(str(path), data)
    back = read_modal_data(str(path))
    _same(data, back)
    assert back.n_modes == 3 and back.n_nodes == 5 and back.interfaces == ["tip"]
    assert back.geometric_stiffness_cases == ["tip.Fz"]
    assert back.provenance()["versions_json"] == {"dolfinx": "0.5.2"}
    assert oct(os.stat(path).st_mode & 0o777) != oct(0o600)  # not mkstemp's private mode


@pytest.fixture(scope="module")
def reduced():
    raw = {
        "mesh": {"builder": "bar", "params": {"length": 0.3, "width": 0.06, "height": 0.04}, "size": 0.03,
                 "hex": True, "order": 1},
        "materials": {"steel": "E=210e9,nu=0.3,rho=7850"},
        "interfaces": {"root": {"surface": "end0"}, "tip": {"surface": "end1", "carries": "forces"}},
        "modes": {"eigen": 3, "frm": ["tip"], "omega0": 100.0},
        "options": {"mode_shapes": True, "stress_modes": True, "damping": {"type": "rayleigh", "beta": 1e-5}},
    }
    return reduce_body(parse_body_file(raw, source="bar.toml", text="# the body file\n"), MPI.COMM_WORLD,
                       command_line="nomo test")


@pytest.mark.roundoff
def test_pipeline_output_round_trips_and_documents_itself(reduced, tmp_path):
    path = str(tmp_path / "bar.h5")
    write_modal_data(path, reduced.data)
    back = read_modal_data(path)
    _same(reduced.data, back)
    root = back.attrs["/"]
    assert root["schema"] == "nomo-modal/1" and root["frame"] == "buckens" and root["normalisation"] == "mass"
    assert "node-major" in root["dof_ordering"]
    assert back.attrs["/units"]["length"] == "m"
    prov = back.provenance()
    assert len(prov["mesh_hash"]) == 64 and prov["command_line"] == "nomo test"
    assert prov["body_file_text"] == "# the body file\n" and "dolfinx" in prov["versions_json"]
    assert back.kinds == ["eigen"] * 3 + ["frm"] * 3
    n = back.n_nodes
    assert back["/modes/shapes"].shape == (3 * n, 6)
    # The stored node coordinates are the rows of the shapes: a rigid check on DOF ordering — the stored
    # translations Bᵀφ at the tip equal the patch-weighted mean of the stored shape rows (end1 at z = 0.3).
    shapes = back["/modes/shapes"].reshape(n, 3, 6)
    nodes, w = back["/interfaces/tip/nodes"], back["/interfaces/tip/weights"]
    # On the plane z = 0.3 up to the rounding of the node coordinates (a convex combination of a cell's
    # corners: a few ε of 0.3), not to the default atol 1e-8 m.
    assert np.allclose(back["/mesh/node_coordinates"][nodes, 2], 0.3, rtol=0, atol=gamma(16) * 0.3)
    mean = np.einsum("k,kcj->cj", w, shapes[nodes])
    # Both are Σ_k w_k φ_k over the patch (Bᵀφ's translation rows are ∫N_k dA/A, the weights the same
    # integrals divided after assembly): sums of 3·n_patch nonzero terms of a quadrature of <= 4 facets ×
    # 25 points, with Σ_k |w_k| = 1 (the Q2 face weights are positive): γ_n·max|φ| each.
    n = 3 * len(nodes) + 4 * 25 + 10
    assert np.allclose(mean, back["/interfaces/tip/motion"][:3], rtol=0, atol=2 * gamma(n) * np.abs(shapes).max())
    # Rayleigh damping as stated: D = β K — one rounded product per entry (α = 0 adds nothing).
    assert np.allclose(back["/reduced/damping"], 1e-5 * back["/reduced/stiffness"], rtol=EPS, atol=0)


def _rewrite(src, dst, edit):
    with h5py.File(src, "r") as f, h5py.File(dst, "w") as g:
        for k in f:
            f.copy(k, g)
        for k, v in f.attrs.items():
            g.attrs[k] = v
        edit(g)


def test_reader_names_a_missing_dataset(tmp_path):
    good = str(tmp_path / "good.h5")
    write_modal_data(good, synthetic())
    bad = str(tmp_path / "old.h5")
    _rewrite(good, bad, lambda g: g.__delitem__("invariants/inertia"))
    with pytest.raises(InputError, match=r"old\.h5: dataset /invariants/inertia missing \(written by an older nomo\?\)"):
        read_modal_data(bad)


def test_reader_refuses_a_newer_schema(tmp_path):
    good = str(tmp_path / "good.h5")
    write_modal_data(good, synthetic())
    bad = str(tmp_path / "new.h5")
    _rewrite(good, bad, lambda g: g.attrs.__setitem__("schema", "nomo-modal/2"))
    with pytest.raises(InputError, match=r"schema nomo-modal/2 is newer than this nomo \(reads nomo-modal/1\): "
                                         r"update nomo"):
        read_modal_data(bad)


def test_reader_checks_shapes_and_kind_of_file(tmp_path):
    good = str(tmp_path / "good.h5")
    write_modal_data(good, synthetic())
    bad = str(tmp_path / "shape.h5")

    def edit(g):
        del g["invariants/inertia"]
        g["invariants/inertia"] = np.zeros(3)
    _rewrite(good, bad, edit)
    with pytest.raises(InputError, match=r"/invariants/inertia has shape \(3,\) but the schema needs \(3, 3\)"):
        read_modal_data(bad)
    other = str(tmp_path / "kgeo.h5")
    _rewrite(good, other, lambda g: g.attrs.__setitem__("schema", "nomo-unit-kgeo/1"))
    with pytest.raises(InputError, match="not a modal data file"):
        read_modal_data(other)
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    with pytest.raises(InputError, match="not an HDF5 file"):
        read_modal_data(str(text))
    with pytest.raises(InputError, match="does not exist"):
        read_modal_data(str(tmp_path / "none.h5"))


def test_failed_write_leaves_no_file(tmp_path):
    data = synthetic()
    bad = ModalData(data.datasets, {**data.attrs, "/modes": {"oops": {"a": 1}}})
    dest = tmp_path / "body.h5"
    with pytest.raises(TypeError, match="JSON text"):
        write_modal_data(str(dest), bad)
    assert list(tmp_path.iterdir()) == []
    # An existing file is left as it was.
    write_modal_data(str(dest), data)
    before = dest.read_bytes()
    with pytest.raises(TypeError):
        write_modal_data(str(dest), bad)
    assert dest.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["body.h5"]
    missing = ModalData({k: v for k, v in data.datasets.items() if k != "/reduced/mass"}, data.attrs)
    with pytest.raises(InputError, match="/reduced/mass missing"):
        write_modal_data(str(tmp_path / "x.h5"), missing)
