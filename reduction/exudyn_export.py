"""Export a modal data file to Exudyn's FFRF reduced-order body data (.npz).

``exudyn.FEM.ObjectFFRFreducedOrderInterface().LoadFromFile('BODY.npz')``
reads the file this module writes (fileVersion 1); its fields are the modal
data file's, renamed (docs/modal-data.md lists both names):

==========================  ===================================  ==========================
Exudyn key                  value                                from
==========================  ===================================  ==========================
modeBasis                   Ψ (3n × m)                           /modes/shapes
massMatrixReduced           ΨᵀMΨ                                 /reduced/mass
stiffnessMatrixReduced      ΨᵀKΨ                                 /reduced/stiffness
xRef                        node positions (3n,)                 /mesh/node_coordinates
Mtt, totalMass              Φ_tᵀMΦ_t, Mtt[0, 0]                  /invariants/nodal_mass_matrix
chiU, chiUtilde             Φ_tᵀM x_I / mass, skew(chiU)         /invariants/nodal_first_moment
inertiaLocal                x̃ᵀMx̃ (about the body origin)         /invariants/nodal_inertia
mPsiTildePsi                Ψ̃ᵀMΨ (3m × m)                        /invariants/psi_tilde_m_psi
mPsiTildePsiTilde           Ψ̃ᵀMΨ̃ (3m × 3m)                       /invariants/psi_tilde_m_psi_tilde
mPhitTPsi                   Φ_tᵀMΨ (3 × m)                       /invariants/translational_coupling
mPhitTPsiTilde              Φ_tᵀMΨ̃ (3 × 3m)                      /invariants/phit_m_psi_tilde
mXRefTildePsi               x̃ᵀMΨ (3 × m)                         /invariants/rotational_coupling
mXRefTildePsiTilde          x̃ᵀMΨ̃ (3 × 3m)                        /invariants/xref_tilde_m_psi_tilde
==========================  ===================================  ==========================

plus ``trigList`` (empty: no surface drawing), ``postProcessingModes`` ({}),
``infoList`` [m, n, 3, 4, 7, 7 + m] (Euler-parameter rigid node) and, ignored
by Exudyn but there for building joints, ``interfaceNodes_<name>`` and
``interfaceWeights_<name>`` (the patch's node numbers into xRef and their
area weights, as MarkerSuperElementRigid takes them), ``interfacePoint_<name>``
(the interface's reference point in the body frame, where nomo puts the
joint: MarkerSuperElementRigid's own point is Σ w_k xRef_k, so its
``offset`` is the difference, 0 when the point is the patch centroid),
``nomoFrame`` ("buckens", "clamped" or "supported") and ``nomoSchema``.

Two things the file cannot say and docs/exudyn.md's recipe does: the other
joint marker belongs at the interface point (an initial joint gap is closed
by Exudyn's first step as an impact), and Exudyn's gravity on this object
(``LoadMassProportional`` on ``MarkerBodyMass``, what
``AddObjectFFRFreducedOrder(gravity=...)`` adds) takes the moment of the
undeformed mass only: the moment (Φ_tᵀMΨ ζ) × g of the deformation is left
out. That term is 0 for Buckens modes (Φ_tᵀMΨ = 0), not for clamped ones.
Exudyn reads rows of Ψ for every marker node, so the export needs the full
mode shapes (``mode_shapes = true`` in the body file). Exudyn's rigid-body
node carries the rigid motion: a set with rigid-body modes is rejected.
The rigid terms are the nodal ones (from M and the nodal positions, what
Exudyn computes itself from the same M), so the npz is consistent with M.
"""
from __future__ import annotations

import os

import numpy as np

from core.errors import InputError
from core.files import atomic_file
from reduction.modal_data import SCHEMA, ModalData

FILE_VERSION = 1
RIGID_NODE_TYPE = "NodeType.RotationEulerParameters"


def _skew(v) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def exudyn_fields(data: ModalData) -> dict:
    """The dict Exudyn's ObjectFFRFreducedOrderInterface.SetWithDictionary reads (fileVersion 1)."""
    src = data.source or "modal data"
    if "/modes/shapes" not in data:
        raise InputError(f"{src}: no full mode shapes (/modes/shapes): Exudyn reads rows of the mode basis for "
                         "every marker node; reduce again with mode_shapes = true under [options]")
    rigid = [i for i, k in enumerate(data.kinds) if k == "rigid"]
    if rigid:
        raise InputError(f"{src}: modes {rigid} are rigid-body modes; Exudyn's floating frame carries the rigid "
                         "motion itself: reduce without rigid modes")
    m, n = data.n_modes, data.n_nodes
    Mtt = np.array(data["/invariants/nodal_mass_matrix"], dtype=float)
    mass = float(Mtt[0, 0])
    chi = np.array(data["/invariants/nodal_first_moment"], dtype=float) / mass
    fields = {
        "fileVersion": FILE_VERSION,
        "type": "ObjectFFRFreducedOrderInterface",
        "modeBasis": np.array(data["/modes/shapes"], dtype=float),
        "trigList": np.zeros((0, 3), dtype=np.int64),
        "postProcessingModes": {},
        "massMatrixReduced": np.array(data["/reduced/mass"], dtype=float),
        "stiffnessMatrixReduced": np.array(data["/reduced/stiffness"], dtype=float),
        "infoList": np.array([m, n, 3, 4, 7, 7 + m]),
        "rigidBodyNodeType": RIGID_NODE_TYPE,
        "xRef": np.array(data["/mesh/node_coordinates"], dtype=float).reshape(-1),
        "inertiaLocal": np.array(data["/invariants/nodal_inertia"], dtype=float),
        "Mtt": Mtt,
        "totalMass": mass,
        "chiU": chi,
        "chiUtilde": _skew(chi),
        "mPsiTildePsi": np.array(data["/invariants/psi_tilde_m_psi"], dtype=float),
        "mPsiTildePsiTilde": np.array(data["/invariants/psi_tilde_m_psi_tilde"], dtype=float),
        "mPhitTPsi": np.array(data["/invariants/translational_coupling"], dtype=float),
        "mPhitTPsiTilde": np.array(data["/invariants/phit_m_psi_tilde"], dtype=float),
        "mXRefTildePsi": np.array(data["/invariants/rotational_coupling"], dtype=float),
        "mXRefTildePsiTilde": np.array(data["/invariants/xref_tilde_m_psi_tilde"], dtype=float),
        "nomoSchema": SCHEMA,
        "nomoFrame": str(data.attr("/", "frame", "buckens")),
    }
    for name in data.interfaces:
        fields[f"interfaceNodes_{name}"] = np.array(data[f"/interfaces/{name}/nodes"], dtype=np.int64)
        fields[f"interfaceWeights_{name}"] = np.array(data[f"/interfaces/{name}/weights"], dtype=float)
        fields[f"interfacePoint_{name}"] = np.asarray(data.attr(f"/interfaces/{name}", "point"),
                                                      dtype=float).reshape(3)
    return fields


def write_exudyn_npz(data: ModalData, path: str) -> str:
    """Write the Exudyn .npz for ``data`` atomically; returns the path written (ends in .npz)."""
    path = os.fspath(path)
    if not path.endswith(".npz"):
        raise InputError(f"Exudyn output '{path}': the file name must end in .npz (Exudyn picks the format "
                         "from the extension)")
    fields = exudyn_fields(data)
    with atomic_file(path, prefix=".nomo-exudyn-") as tmp:
        np.savez(tmp, **fields)
    return path
