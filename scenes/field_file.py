"""Deformed bodies over time as one XDMF/HDF5 time series (`nomo simulate --fields`), for ParaView.

    fields.xdmf   a temporal collection of frames; each frame a spatial collection of the bodies,
                  every body one unstructured grid (its cells' corners, VTK order)
    fields.h5     the arrays (h5py; schema nomo-fields/1):
                  /bodies/<body>/cells (c, 4 | 8) int64, /bodies/<body>/node_ids (k,) (indices into the
                  modal data file's nodes; -1 for a box), /frames/<i>/<body>/geometry (k, 3) the
                  rigidly placed nodes r + A X, /frames/<i>/<body>/deformation (k, 3) A Φ q in inertial
                  axes (m); /frames/<i>/<body>/von_mises (c,) Pa per cell, for bodies with stress modes;
                  /time (T,) s; root attributes schema, title, magnification

The node positions of the deformed body are geometry + deformation; ParaView shows the deformation
magnified by s with the filter *Warp By Vector* (vector: deformation, scale factor s); the file's
``magnification`` (also an XDMF Information) is the factor the animation uses. Floats are stored
in single precision (7 digits: 0.5 µm on a 5 m wing, 1e-7 of each deformation), which is what a
viewer draws. Both files are staged and renamed together (core.files.staged_files).
"""
from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import numpy as np

from core.files import staged_files

SCHEMA = "nomo-fields/1"
TOPOLOGY = {"hexahedron": "Hexahedron", "tetrahedron": "Tetrahedron"}


def write_field_file(xdmf_path: str, shapes: list, times: np.ndarray, frames, *, magnification: float = 1.0,
                     title: str = "", comm=None) -> list[str]:
    """Write ``fields.xdmf`` and its ``.h5`` beside it; the two paths.

    shapes: [multibody.fields.BodyShape]; times (T,) s; frames: an iterable of T lists, one
    (geometry (k, 3), deformation (k, 3)[, von Mises (c,) or None]) tuple per shape (so that a long run
    is written frame by frame). ``comm``: the communicator of staged_files (default COMM_SELF: one writer).
    """
    import h5py

    if comm is None:
        from mpi4py import MPI

        comm = MPI.COMM_SELF
    h5_path = os.path.splitext(xdmf_path)[0] + ".h5"
    h5_name = os.path.basename(h5_path)
    times = np.asarray(times, dtype=float)
    grids = []
    with staged_files([h5_path, xdmf_path], comm=comm) as (tmp_h5, tmp_xdmf):
        with h5py.File(tmp_h5, "w") as h:
            h.attrs["schema"] = SCHEMA
            h.attrs["title"] = title
            h.attrs["magnification"] = float(magnification)
            h.attrs["meaning"] = ("node position = geometry + deformation (m, inertial); geometry = r + A X, "
                                  "deformation = A Phi q")
            h["time"] = times
            h["time"].attrs["unit"] = "s"
            for s in shapes:
                g = h.create_group(f"bodies/{s.name}")
                g["cells"] = np.asarray(s.cells, dtype=np.int64)
                g["node_ids"] = np.asarray(s.node_ids, dtype=np.int64)
                g.attrs["cell_type"] = s.cell_type
                g.attrs["kind"] = s.kind
            n = 0
            for i, frame in enumerate(frames):
                body_grids = []
                for s, entry in zip(shapes, frame):
                    geo, dfm = entry[0], entry[1]
                    vm = entry[2] if len(entry) > 2 else None
                    base = f"frames/{i:06d}/{s.name}"
                    h.create_dataset(f"{base}/geometry", data=np.asarray(geo, dtype=np.float32))
                    h.create_dataset(f"{base}/deformation", data=np.asarray(dfm, dtype=np.float32))
                    if vm is not None:
                        h.create_dataset(f"{base}/von_mises", data=np.asarray(vm, dtype=np.float32))
                    body_grids.append(_grid_xml(s, h5_name, base, vm is not None))
                grids.append(f'    <Grid Name="frame {i}" GridType="Collection" CollectionType="Spatial">\n'
                             f'      <Time Value="{float(times[i])!r}"/>\n' + "".join(body_grids) + "    </Grid>\n")
                n += 1
            if n != times.size:
                raise ValueError(f"field output: {n} frames for {times.size} times")
        with open(tmp_xdmf, "w") as fh:
            fh.write('<?xml version="1.0"?>\n<Xdmf Version="3.0">\n  <Domain>\n'
                     f'  <Information Name="magnification" Value="{float(magnification)!r}"/>\n'
                     f'  <Information Name="title" Value={quoteattr(title)}/>\n'
                     '  <Grid Name="bodies" GridType="Collection" CollectionType="Temporal">\n'
                     + "".join(grids) + "  </Grid>\n  </Domain>\n</Xdmf>\n")
    return [xdmf_path, h5_path]


def _grid_xml(s, h5_name: str, base: str, stress: bool = False) -> str:
    c, corners = s.cells.shape
    k = s.nodes.shape[0]
    vm = ('        <Attribute Name="von_mises" AttributeType="Scalar" Center="Cell">\n'
          f'          <DataItem Format="HDF" NumberType="Float" Precision="4" Dimensions="{c}">'
          f'{h5_name}:/{base}/von_mises</DataItem>\n        </Attribute>\n') if stress else ""
    return (f'      <Grid Name="{s.name}" GridType="Uniform">\n'
            f'        <Topology TopologyType="{TOPOLOGY[s.cell_type]}" NumberOfElements="{c}" '
            f'NodesPerElement="{corners}">\n'
            f'          <DataItem Format="HDF" NumberType="Int" Precision="8" Dimensions="{c} {corners}">'
            f'{h5_name}:/bodies/{s.name}/cells</DataItem>\n        </Topology>\n'
            '        <Geometry GeometryType="XYZ">\n'
            f'          <DataItem Format="HDF" NumberType="Float" Precision="4" Dimensions="{k} 3">'
            f'{h5_name}:/{base}/geometry</DataItem>\n        </Geometry>\n'
            '        <Attribute Name="deformation" AttributeType="Vector" Center="Node">\n'
            f'          <DataItem Format="HDF" NumberType="Float" Precision="4" Dimensions="{k} 3">'
            f'{h5_name}:/{base}/deformation</DataItem>\n        </Attribute>\n'
            + vm + '      </Grid>\n')


def read_field_file(xdmf_path: str) -> dict:
    """The time series back from the XDMF (its structure) and the .h5 (the arrays): for tests and renders.

    {"time": (T,), "magnification": s, "frames": [{body: (geometry (k, 3), deformation (k, 3))}],
    "von_mises": [{body: (c,)}] (bodies with stress modes), "cells": {body: (c, corners)},
    "node_ids": {body: (k,)}}: what each frame's Grid points to, read through the XDMF's DataItem
    paths (so a test checks what ParaView would read).
    """
    import xml.etree.ElementTree as ET

    import h5py

    folder = os.path.dirname(os.path.abspath(xdmf_path))
    root = ET.parse(xdmf_path).getroot()
    info = {i.get("Name"): i.get("Value") for i in root.iter("Information")}
    temporal = root.find("Domain/Grid")
    out = {"time": [], "frames": [], "von_mises": [], "cells": {}, "node_ids": {},
           "magnification": float(info["magnification"])}
    files: dict = {}

    def item(el):
        name, path = el.text.strip().split(":", 1)
        if name not in files:
            files[name] = h5py.File(os.path.join(folder, name), "r")
        return files[name][path][()]

    try:
        for frame in temporal.findall("Grid"):
            out["time"].append(float(frame.find("Time").get("Value")))
            bodies, stresses = {}, {}
            for g in frame.findall("Grid"):
                name = g.get("Name")
                if name not in out["cells"]:
                    out["cells"][name] = item(g.find("Topology/DataItem"))
                    out["node_ids"][name] = files[next(iter(files))][f"bodies/{name}/node_ids"][()]
                att = {a.get("Name"): a for a in g.findall("Attribute")}
                bodies[name] = (item(g.find("Geometry/DataItem")), item(att["deformation"].find("DataItem")))
                if "von_mises" in att:
                    stresses[name] = item(att["von_mises"].find("DataItem"))
            out["frames"].append(bodies)
            out["von_mises"].append(stresses)
    finally:
        for f in files.values():
            f.close()
    out["time"] = np.array(out["time"])
    return out
