"""The deformed bodies of a finished scene run: `nomo simulate --fields` and `nomo demo`.

    outcome (system, recorded states) + modal data paths
        ─► a BodyShape per body (multibody/fields.py: the file's mesh, or the box of a rigid body)
        ─► frames every ``dt`` seconds of simulated time (states interpolated between output steps)
        ─► DIR/fields.xdmf + DIR/fields.h5 (scenes/field_file.py), and with ``animation``
           DIR/animation.gif or .mp4 (scenes/animation.py), deformation magnified by the same factor

The field step is the user's (``--fields-dt``), independent of the solver's step; it may not be
finer than the scene's output step ([output].dt), whose recorded states the frames come from.
The magnification (``--fields-scale``, default automatic) makes the largest deformation of the run
5 % of the scene's extent, rounded down to 1, 2 or 5 × 10^k, and never below 1.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from core.errors import InputError

#: the largest magnified deformation as a fraction of the scene's extent (automatic magnification)
VISIBLE_FRACTION = 0.05


@dataclass(frozen=True)
class FieldOptions:
    """What to write: frames every ``dt`` s (None: every recorded output step), ``scale`` the magnification
    (None: automatic), ``animation`` the movie too, ``frames_per_second`` of the movie."""

    dt: float | None = None
    scale: float | None = None
    animation: bool = False
    frames_per_second: float = 10.0


def check_field_options(opts: FieldOptions, output_dt: float, name: str = "--fields-dt") -> None:
    """Raise InputError before any work when the field step or the magnification cannot be used."""
    if opts.dt is not None:
        if not (isinstance(opts.dt, (int, float)) and math.isfinite(opts.dt) and opts.dt > 0):
            raise InputError(f"{name} {opts.dt!r}: give a positive number of seconds (e.g. {name} 1.0)")
        if opts.dt < output_dt * (1 - 1e-9):
            raise InputError(f"{name} {opts.dt:g} s is finer than the scene's output step output.dt = {output_dt:g} s, "
                             f"whose states the frames are made from: give {name} {output_dt:g} or more, or "
                             f"--set output.dt={opts.dt:g}")
    if opts.scale is not None and not (math.isfinite(opts.scale) and opts.scale > 0):
        raise InputError(f"--fields-scale {opts.scale!r}: give a positive magnification (1 = true scale)")


def nice_floor(x: float) -> float:
    """The largest 1, 2 or 5 × 10^k not above ``x`` (x > 0)."""
    k = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0 ** k <= x * (1 + 1e-12):
            return m * 10.0 ** k
    return 10.0 ** k  # pragma: no cover - m = 1 always fits


class SceneFields:
    """The frames of one run: shapes, times, and per frame the placed nodes and deformation of every body."""

    def __init__(self, bodies: dict, result, modal_paths: dict, dt: float | None):
        from multibody.fields import body_shape, body_states, frame_times
        from reduction.modal_data import read_modal_data

        t = np.asarray(result.t, dtype=float)
        self.times = t.copy() if dt is None else frame_times(float(t[0]), float(t[-1]), dt)
        self.shapes, self.states, self.stress = [], [], []
        files: dict = {}                              # each modal data file read once (six panels share one)
        for name, body in bodies.items():
            path = modal_paths.get(name)
            if path is not None and path not in files:
                files[path] = read_modal_data(path)
            data = files.get(path)
            shape = body_shape(body, data)
            self.shapes.append(shape)
            self.states.append(body_states(result, name, self.times))
            # von Mises per drawn cell where the file has stress modes (multibody/stress.py)
            self.stress.append(None if data is None else _stress_of(data, shape, body.n_modes))
        self.faces = [s.boundary_faces() for s in self.shapes]     # the surfaces an animation draws

    def frame(self, i: int) -> list[tuple]:
        """[(r + A X (k, 3), A Φ q (k, 3), von Mises per cell (c,) Pa or None)] of every body at times[i] (m)."""
        from multibody.fields import placed

        out = []
        for shape, (r, A, q), st in zip(self.shapes, self.states, self.stress):
            g, d = placed(shape, r[i:i + 1], A[i:i + 1], q[i:i + 1])
            out.append((g[0], d[0], None if st is None else st[0].von_mises(q[i])[st[1]]))
        return out

    def frames(self):
        """Every frame in turn (a generator: one frame in memory at a time)."""
        return (self.frame(i) for i in range(self.times.size))

    def extent_and_peak(self) -> tuple[float, float]:
        """(the diagonal of the box around every placed node over the run (m), the largest |deformation| (m))."""
        lo, hi, peak = np.full(3, np.inf), np.full(3, -np.inf), 0.0
        for fr in self.frames():
            for g, d, _ in fr:
                lo, hi = np.minimum(lo, g.min(axis=0)), np.maximum(hi, g.max(axis=0))
                if d.size:
                    peak = max(peak, float(np.linalg.norm(d, axis=1).max()))
        return float(np.linalg.norm(hi - lo)), peak

    def magnification(self, scale: float | None = None) -> float:
        """``scale``, or the automatic one (module docstring)."""
        if scale is not None:
            return float(scale)
        extent, peak = self.extent_and_peak()
        if peak <= 0 or extent <= 0:
            return 1.0
        return max(1.0, nice_floor(VISIBLE_FRACTION * extent / peak))


def _stress_of(data, shape, n_modes):
    """(StressRecovery, the stress cell of each drawn cell) when the body's file has stress modes, else None.

    The drawn cells (/mesh/cells) and the stress cells (/stress_modes/cell_centres) are matched by their
    centres (the nearest stress cell to the mean of each drawn cell's corners).
    """
    if not n_modes or shape.kind != "mesh" or "/stress_modes/values" not in data:
        return None
    from scipy.spatial import cKDTree

    from multibody.stress import StressRecovery

    rec = StressRecovery.from_modal_data(data, shape.name, n_modes)
    centres = shape.nodes[shape.cells].mean(axis=1)
    return rec, cKDTree(rec.centres).query(centres)[1]


def write_scene_fields(outdir: str, outcome, modal_paths: dict, opts: FieldOptions, title: str = "") -> dict:
    """Write DIR/fields.xdmf, DIR/fields.h5 and (opts.animation) the animation; {"files", "magnification", ...}."""
    from scenes.field_file import write_field_file

    sf = SceneFields(outcome.setup.bodies, outcome.result, modal_paths, opts.dt)
    s = sf.magnification(opts.scale)
    files = write_field_file(os.path.join(outdir, "fields.xdmf"), sf.shapes, sf.times, sf.frames(),
                             magnification=s, title=title)
    info = {"files": files, "magnification": s, "frames": int(sf.times.size),
            "dt": None if opts.dt is None else float(opts.dt)}
    if opts.animation:
        from scenes.animation import write_animation

        info["files"].append(write_animation(os.path.join(outdir, "animation"), sf, s, title=title,
                                             fps=opts.frames_per_second))
    return info
