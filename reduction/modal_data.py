"""The modal data file: one reduced flexible body in HDF5, schema ``nomo-modal/1``.

A :class:`ModalData` is a plain tree: ``datasets`` maps an absolute HDF5 path
("/invariants/inertia") to a numpy array, ``attrs`` maps a group path ("/",
"/modes") to its attributes (str, int, float, bool or 1-D numeric arrays;
structured provenance is stored as JSON text). The writer puts exactly that
tree into the file and the reader returns exactly it (bit for bit), after
checking the schema and every required dataset's shape. What each dataset
means, with its formula and units, is docs/modal-data.md; the names and
shapes are :data:`REQUIRED` and :data:`OPTIONAL` below.

Shapes use n = nodes of the displacement space, m = modes, c = cells; the
DOF ordering is node-major (DOF 3i + k is component k = x, y, z of node i),
the global numbering of the run that wrote the file.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field

import numpy as np

from core.errors import InputError
from core.files import write_bytes
from reference.hdf5_files import hdf5_image, hdf5_in_memory

SCHEMA_NAME = "nomo-modal"
SCHEMA_VERSION = 1
SCHEMA = f"{SCHEMA_NAME}/{SCHEMA_VERSION}"

# path -> shape in symbols: n nodes, m modes (ints are fixed sizes).
REQUIRED: dict[str, tuple] = {
    "/mesh/node_coordinates": ("n", 3),
    "/modes/kinds": ("m",),
    "/modes/generators": ("m",),
    "/modes/frequencies_hz": ("m",),
    "/reduced/mass": ("m", "m"),
    "/reduced/stiffness": ("m", "m"),
    "/reduced/damping": ("m", "m"),
    "/invariants/mass": (),
    "/invariants/first_moment": (3,),
    "/invariants/centre_of_mass": (3,),
    "/invariants/inertia": (3, 3),
    "/invariants/translational_coupling": (3, "m"),
    "/invariants/rotational_coupling": (3, "m"),
    "/invariants/inertia_first_order": ("m", 3, 3),
    "/invariants/psi_tilde_m_psi": ("3m", "m"),
    "/invariants/psi_tilde_m_psi_tilde": ("3m", "3m"),
    "/invariants/phit_m_psi_tilde": (3, "3m"),
    "/invariants/xref_tilde_m_psi_tilde": (3, "3m"),
    "/invariants/nodal_mass_matrix": (3, 3),
    "/invariants/nodal_first_moment": (3,),
    "/invariants/nodal_inertia": (3, 3),
}
# Present when the body file asks for them.
OPTIONAL: dict[str, tuple] = {
    "/modes/shapes": ("3n", "m"),
    "/stress_modes/values": ("m", "c", 6),
    "/stress_modes/cell_centres": ("c", 3),
    # model C (options.second_order): the quadratic and cubic SVK stiffness of the modes
    "/second_order/k2": ("m", "m", "m"),
    "/second_order/k3": ("m", "m", "m", "m"),
}
# Optional too: the cells' corner nodes (indices into /mesh/node_coordinates, VTK order;
# reference/cell_nodes.py) for field output, (c, 4) tetrahedra or (c, 8) hexahedra (checked by _check_cells).
CELLS = "/mesh/cells"
# Per interface <name>: Bᵀφ of every mode and the patch nodes (indices into /mesh/node_coordinates).
INTERFACE_DATASETS: dict[str, tuple] = {"motion": (6, "m"), "nodes": ("k",), "weights": ("k",)}
# Per unit load case <case> of /geometric_stiffness: Φᵀ K̂_geo Φ.
GEOMETRIC_STIFFNESS_SHAPE = ("m", "m")
REQUIRED_ROOT_ATTRS = ("schema", "title", "frame", "normalisation", "dof_ordering", "n_nodes", "n_dofs", "n_modes")

_ATTR_TYPES = (str, int, float, bool, np.integer, np.floating, np.bool_)


@dataclass(frozen=True)
class ModalData:
    """The contents of a modal data file (see the module docstring)."""

    datasets: dict = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)
    source: str = ""

    def __getitem__(self, path: str) -> np.ndarray:
        key = path if path.startswith("/") else "/" + path
        try:
            return self.datasets[key]
        except KeyError:
            raise InputError(f"{self.source or 'modal data'}: dataset {key} missing") from None

    def __contains__(self, path: str) -> bool:
        return (path if path.startswith("/") else "/" + path) in self.datasets

    def attr(self, group: str, name: str, default=None):
        """Attribute ``name`` of group ``group`` ("/", "/modes", ...), or ``default`` when absent."""
        return self.attrs.get(group, {}).get(name, default)

    @property
    def n_modes(self) -> int:
        """Number m of modes (the length of /modes/frequencies_hz)."""
        return int(self["/modes/frequencies_hz"].shape[0])

    @property
    def n_nodes(self) -> int:
        """Number n of mesh nodes (rows of /mesh/node_coordinates)."""
        return int(self["/mesh/node_coordinates"].shape[0])

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Mode frequencies (Hz), shape (m,)."""
        return self["/modes/frequencies_hz"]

    @property
    def kinds(self) -> list[str]:
        """The kind of every mode (/modes/kinds as str), length m."""
        return [str(k) for k in self["/modes/kinds"]]

    @property
    def interfaces(self) -> list[str]:
        """Names of the interfaces under /interfaces, sorted."""
        names = {p.split("/")[2] for p in self.datasets if p.startswith("/interfaces/")}
        return sorted(names)

    @property
    def geometric_stiffness_cases(self) -> list[str]:
        """Names of the unit load cases under /geometric_stiffness, sorted."""
        return sorted(p.split("/", 2)[2] for p in self.datasets if p.startswith("/geometric_stiffness/"))

    def provenance(self) -> dict:
        """The /provenance attributes, JSON values decoded."""
        out = {}
        for k, v in self.attrs.get("/provenance", {}).items():
            out[k] = json.loads(v) if isinstance(v, str) and k.endswith("_json") else v
        return out


# ---------------------------------------------------------------- writing
#: root attribute holding the content hash of a cache entry's inputs (scenes/plan.py's modal data key)
CACHE_KEY_ATTR = "cache_key"


def write_modal_data(path: str, data: ModalData, cache_key: str | None = None) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file beside it, renamed when complete).

    Serial: call on one rank (the reduce pipeline gathers to rank 0 first). The tree is validated
    first, so a file that is written can be read. The HDF5 file is built in memory and its image
    written with plain file I/O: a full disk is an OutputError with no temporary left (HDF5 closing
    a half-written file after a failed write crashes the process). ``cache_key``: the content hash
    of the inputs, stored as the root attribute ``cache_key`` so that a cache verifies its entries.
    """
    validate(data, source=path)
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(f"modal data output '{path}': folder '{folder}' does not exist; create it first")
    with hdf5_in_memory() as f:
        for p, arr in sorted(data.datasets.items()):
            arr = np.asarray(arr)
            if arr.dtype.kind in "UO":
                import h5py

                f.create_dataset(p, data=np.array([str(s) for s in arr.reshape(-1)], dtype=object).reshape(arr.shape),
                                 dtype=h5py.string_dtype())
            else:
                f.create_dataset(p, data=arr)
        for group, attrs in data.attrs.items():
            # a path names a group or a dataset (attributes of one dataset, e.g. /reduced/damping)
            obj = f if group == "/" else (f[group] if group in f else f.require_group(group))
            for k, v in attrs.items():
                obj.attrs[k] = _attr_value(group, k, v)
        if cache_key is not None:
            f.attrs[CACHE_KEY_ATTR] = str(cache_key)
        image = hdf5_image(f)
    write_bytes(path, image, prefix=".nomo-modal-")


def cache_entry_state(path: str, cache_key: str) -> tuple[str, str]:
    """("hit" | "missing" | "bad", why) of a cached modal data file that must hold the inputs' ``cache_key``.

    "bad" when the file does not open as HDF5 (truncated, corrupt), is not modal data, or carries
    another content hash (a file copied in under the wrong name): the caller recomputes it with a
    warning. A quick check (the root attributes); a full read still validates every dataset.
    """
    import h5py

    if not os.path.isfile(path):
        return "missing", "not in the cache"
    try:
        with h5py.File(path, "r") as f:
            schema = f.attrs.get("schema")
            stored = f.attrs.get(CACHE_KEY_ATTR)
    except (OSError, RuntimeError, KeyError, ValueError) as exc:
        return "bad", f"unreadable ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'no detail'}): truncated or corrupt"
    try:
        check_schema(schema, path)
    except InputError as exc:
        return "bad", str(exc)
    stored = stored.decode() if isinstance(stored, bytes) else stored
    if stored is None:
        return "bad", "carries no content hash of its inputs (not written by this cache)"
    if str(stored) != str(cache_key):
        return "bad", f"holds the modal data of other inputs (content hash {stored}, expected {cache_key})"
    return "hit", "content hash verified"


def _attr_value(group, key, v):
    if isinstance(v, _ATTR_TYPES):
        return v
    if isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype.kind in "biuf":
        return v
    raise TypeError(f"modal data attribute {group}:{key} = {v!r}: must be str, int, float, bool or a 1-D numeric "
                    "array (store structured values as JSON text in a key ending in _json)")


# ---------------------------------------------------------------- reading
def read_modal_data(path: str) -> ModalData:
    """Read and check a modal data file; InputError says what is missing or too new."""
    import h5py

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError(f"modal data file '{path}' does not exist (write one with `nomo reduce BODY.toml -o {path}`)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise InputError(f"{path}: not an HDF5 file ({exc})") from None
    with f:
        check_schema(f.attrs.get("schema"), path)
        datasets, attrs = {}, {}
        attrs["/"] = {k: _read_attr(v) for k, v in f.attrs.items()}

        def visit(name, obj):
            p = "/" + name
            if isinstance(obj, h5py.Dataset):
                if h5py.check_string_dtype(obj.dtype) is not None:
                    datasets[p] = np.array(obj.asstr()[()], dtype=str)
                else:
                    datasets[p] = obj[()]
            if obj.attrs:
                attrs[p] = {k: _read_attr(v) for k, v in obj.attrs.items()}

        f.visititems(visit)
    data = ModalData(datasets, attrs, source=path)
    validate(data, source=path)
    return data


def _read_attr(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def check_schema(schema, source: str) -> None:
    """Raise InputError unless ``schema`` is nomo-modal/k with k <= SCHEMA_VERSION."""
    if schema is None:
        raise InputError(f"{source}: no 'schema' attribute: not a nomo modal data file (write one with `nomo reduce`)")
    schema = schema.decode() if isinstance(schema, bytes) else str(schema)
    m = re.fullmatch(r"([a-z-]+)/(\d+)", schema)
    if m is None or m.group(1) != SCHEMA_NAME:
        raise InputError(f"{source}: schema '{schema}' is not a modal data file ({SCHEMA_NAME}/N); "
                         "is it another nomo file (a reference result, unit geometric stiffness)?")
    version = int(m.group(2))
    if version > SCHEMA_VERSION:
        raise InputError(f"{source}: schema {schema} is newer than this nomo (reads {SCHEMA}): update nomo")
    if version < 1:
        raise InputError(f"{source}: schema {schema} is not a version this nomo reads ({SCHEMA})")


def validate(data: ModalData, source: str = "modal data") -> None:
    """Every required dataset present with its shape; optional and per-interface ones shaped right."""
    root = data.attrs.get("/", {})
    check_schema(root.get("schema"), source)
    for p in REQUIRED:
        if p not in data.datasets:
            raise InputError(f"{source}: dataset {p} missing (written by an older nomo?)")
    for k in REQUIRED_ROOT_ATTRS:
        if k not in root:
            raise InputError(f"{source}: root attribute '{k}' missing (written by an older nomo?)")
    sizes = {"m": data.datasets["/modes/frequencies_hz"].shape[0] if data.datasets["/modes/frequencies_hz"].ndim else -1,
             "n": data.datasets["/mesh/node_coordinates"].shape[0]}
    if "/stress_modes/cell_centres" in data.datasets:
        sizes["c"] = data.datasets["/stress_modes/cell_centres"].shape[0]
    if CELLS in data.datasets:
        _check_cells(source, data.datasets[CELLS], sizes)
    for p, shape in {**REQUIRED, **{k: v for k, v in OPTIONAL.items() if k in data.datasets}}.items():
        _check_shape(source, p, data.datasets[p], shape, sizes)
    for name in data.interfaces:
        for ds, shape in INTERFACE_DATASETS.items():
            p = f"/interfaces/{name}/{ds}"
            if p not in data.datasets:
                raise InputError(f"{source}: dataset {p} missing (written by an older nomo?)")
        sizes["k"] = data.datasets[f"/interfaces/{name}/nodes"].shape[0] if data.datasets[f"/interfaces/{name}/nodes"].ndim else -1
        for ds, shape in INTERFACE_DATASETS.items():
            _check_shape(source, f"/interfaces/{name}/{ds}", data.datasets[f"/interfaces/{name}/{ds}"], shape, sizes)
    for case in data.geometric_stiffness_cases:
        _check_shape(source, f"/geometric_stiffness/{case}", data.datasets[f"/geometric_stiffness/{case}"],
                     GEOMETRIC_STIFFNESS_SHAPE, sizes)
    if int(root["n_modes"]) != sizes["m"] or int(root["n_nodes"]) != sizes["n"]:
        raise InputError(f"{source}: root attributes say {root['n_modes']} modes and {root['n_nodes']} nodes, the "
                         f"datasets hold {sizes['m']} and {sizes['n']}: the file is inconsistent")


def _check_cells(source, cells, sizes) -> None:
    """/mesh/cells: 4 or 8 corners per cell, as many cells as the stress modes', node indices in range."""
    shape = np.shape(cells)
    if len(shape) != 2 or shape[1] not in (4, 8):
        raise InputError(f"{source}: dataset /mesh/cells has shape {shape}; the schema needs (c, 4) tetrahedra "
                         "or (c, 8) hexahedra")
    if sizes.setdefault("c", shape[0]) != shape[0]:
        raise InputError(f"{source}: dataset /mesh/cells has {shape[0]} cells, /stress_modes/cell_centres "
                         f"{sizes['c']}: the file is inconsistent")
    if shape[0] and (np.min(cells) < 0 or np.max(cells) >= sizes["n"]):
        raise InputError(f"{source}: dataset /mesh/cells names nodes {int(np.min(cells))} to {int(np.max(cells))}, "
                         f"outside the {sizes['n']} nodes of /mesh/node_coordinates: the file is inconsistent")


def _check_shape(source, path, arr, shape, sizes) -> None:
    want = tuple(_size(s, sizes) for s in shape)
    got = tuple(np.shape(arr))
    if got != want:
        text = ", ".join(f"{k} = {v}" for k, v in sizes.items() if v >= 0)
        raise InputError(f"{source}: dataset {path} has shape {got} but the schema needs {want} ({text})")


def _size(symbol, sizes) -> int:
    if isinstance(symbol, int):
        return symbol
    if symbol[0].isdigit():
        return int(symbol[:-1]) * sizes[symbol[-1]]
    return sizes[symbol]
