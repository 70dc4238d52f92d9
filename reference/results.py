"""The result of a nodal analysis and its HDF5 file.

File layout (schema ``nomo-reference/1``):

    /                      attrs: schema, analysis, n_dofs, ranks, wall_s, units, case (TOML text), versions (JSON)
    /interfaces/<name>/u   (n_steps, 3) translation of the reference point, m
    /interfaces/<name>/rot (n_steps, 3) rotation (small-angle vector of the patch fit; nonlinear analyses:
                           the finite rotation vector of the patch's rigid fit, reference/finite_motion.py), rad
    /steps/time or /steps/load_factor   (n_steps,) what the steps are
    /extra/<key>           analysis-specific arrays (buckling factors, Newton iterations, energy ...)

A transient that failed part way is written too (:class:`IncompleteAnalysis`): its steps end at
the last converged one, and the summary says ``complete = false`` with the failure's message.

Only rank 0 writes; interface histories are global numbers.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from core.errors import ConvergenceError

SCHEMA = "nomo-reference/1"


@dataclass
class AnalysisResult:
    """What a nodal analysis returns and :func:`write_results` stores.

    steps: times (s) or load factors, as ``step_kind`` says (the /steps dataset's name); histories:
    {interface: (n_steps, 6) array of ux, uy, uz (m) and rx, ry, rz (rad)}; summary: the analysis'
    JSON numbers; extra: its arrays (/extra in the file).
    """

    analysis: str
    steps: np.ndarray                                   # times (s) or load factors
    step_kind: str                                      # "time" | "load_factor" | "static"
    histories: dict[str, np.ndarray]                    # interface -> (n_steps, 6)
    summary: dict = field(default_factory=dict)         # analysis-specific JSON numbers
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def final_interfaces(self) -> dict:
        """{interface: {"u": [m], "rot": [rad]}} at the last step."""
        return {name: {"u": h[-1, :3].tolist(), "rot": h[-1, 3:].tolist()} for name, h in self.histories.items()}


class IncompleteAnalysis(ConvergenceError):
    """An analysis that failed part way; ``result`` holds what it computed up to the failure.

    Its summary has ``complete = false``, ``failure`` (the message) and the last good step, so a
    result file written from it says it is incomplete.
    """

    def __init__(self, message: str, result: AnalysisResult):
        super().__init__(message)
        self.result = result


def write_results(path: str, result: AnalysisResult, meta: dict) -> None:
    """Write ``result`` as the HDF5 file ``path`` (the module docstring's layout); ``meta`` goes to the root attributes.

    Numbers and strings of ``meta`` as they are, anything else as JSON.
    """
    from reference.hdf5_files import write_hdf5

    def fill(f):
        f.attrs["schema"] = SCHEMA
        f.attrs["analysis"] = result.analysis
        f.attrs["units"] = "SI: m, rad, N, N*m, s"
        for k, v in meta.items():
            f.attrs[k] = v if isinstance(v, (int, float, str)) else json.dumps(v)
        f.attrs["summary"] = json.dumps(result.summary, default=_json_default)
        g = f.create_group("interfaces")
        for name, h in result.histories.items():
            gi = g.create_group(name)
            gi.create_dataset("u", data=np.asarray(h)[:, :3])
            gi.create_dataset("rot", data=np.asarray(h)[:, 3:])
        s = f.create_group("steps")
        s.create_dataset(result.step_kind, data=np.asarray(result.steps, dtype=float))
        e = f.create_group("extra")
        for k, v in result.extra.items():
            e.create_dataset(k, data=np.asarray(v))

    write_hdf5(path, fill)      # built in memory: a full disk is an OutputError, not a crash


def read_results(path: str) -> dict:
    """A result file as a dict: analysis, summary, interfaces ({name: {"u", "rot"}}), steps, extra.

    ValueError when the file's schema is not ``nomo-reference/1``.
    """
    import h5py

    with h5py.File(path, "r") as f:
        if f.attrs.get("schema") != SCHEMA:
            raise ValueError(f"{path}: schema {f.attrs.get('schema')!r}, expected {SCHEMA}")
        out = {"analysis": f.attrs["analysis"], "summary": json.loads(f.attrs["summary"]), "interfaces": {}}
        for name, g in f["interfaces"].items():
            out["interfaces"][name] = {"u": g["u"][()], "rot": g["rot"][()]}
        out["steps"] = {k: v[()] for k, v in f["steps"].items()}
        out["extra"] = {k: v[()] for k, v in f["extra"].items()}
    return out


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o).__name__)
