"""Small bodies for the multibody tests (synthetic lattice trusses, no DOLFINx).

* ``cantilever_data``: a 1 m × 0.1 m × 0.05 m lattice beam (9 × 3 × 2 nodes,
  2 kg) with root and tip interfaces, clamped frame at the root: the modes
  have nonzero translational and rotational couplings, so every inertia
  invariant is exercised;
* ``plate_data``: a free-free lattice plate (Buckens frame) with two edge
  interfaces, for chains of panels.
"""
from __future__ import annotations

import functools

import numpy as np

from multibody.synthetic import lattice, lattice_modal_data


@functools.lru_cache(maxsize=None)
def cantilever_lattice(EA: float = 1e6):
    return lattice((9, 3, 2), (1.0, 0.1, 0.05), mass=2.0, EA=EA)


def end_patches(lat, length: float):
    X = lat.nodes
    return {"root": np.where(X[:, 0] < 1e-9)[0], "tip": np.where(X[:, 0] > length - 1e-9)[0]}


@functools.lru_cache(maxsize=None)
def cantilever_data(n_modes: int = 6, EA: float = 1e6, rayleigh=(0.0, 0.0), geometric_stiffness: bool = False):
    lat = cantilever_lattice(EA)
    return lattice_modal_data(lat, end_patches(lat, 1.0), n_modes, frame="clamped", frame_interface="root",
                              rayleigh=rayleigh, geometric_stiffness=geometric_stiffness, title="lattice cantilever")


@functools.lru_cache(maxsize=None)
def plate_data(n_modes: int = 10, shape=(9, 7, 2), size=(2.0, 1.5, 0.025), mass: float = 202.0, EA: float = 2e7,
               rayleigh=(0.0, 1e-4)):
    lat = lattice(shape, size, mass=mass, EA=EA)
    X = lat.nodes
    faces = {"edge0": np.where(X[:, 0] < 1e-9)[0], "edge1": np.where(X[:, 0] > size[0] - 1e-9)[0]}
    return lattice_modal_data(lat, faces, n_modes, rayleigh=rayleigh, title="lattice plate")
