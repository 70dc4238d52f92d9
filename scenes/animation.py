"""An animation of a scene run, rendered headless with matplotlib from the field output's frames.

Each frame draws the surface of every body (the faces of one cell only: multibody.fields.BodyShape.
boundary_faces) at r + A X + s A Φ q, s the magnification, shaded by the angle of each face to a fixed
light, with the time and "deformation × s" written on it. The axes are fixed over the run (the box
around every drawn node) with equal scales. The movie is an MP4 when matplotlib finds ffmpeg, else
a GIF (Pillow); it is written to a temporary file and renamed when complete.
"""
from __future__ import annotations

import numpy as np

from core.files import atomic_file

LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
COLOURS = {"mesh": np.array([0.55, 0.70, 0.90]), "box": np.array([0.70, 0.70, 0.70])}


def frame_polygons(sf, i: int, scale: float) -> dict:
    """{body: (f, 3 | 4, 3)} the surface faces of every body in frame ``i``, deformation magnified by ``scale`` (m)."""
    return {shape.name: (geo + scale * dfm)[faces]
            for shape, faces, (geo, dfm, _) in zip(sf.shapes, sf.faces, sf.frame(i))}


def caption(t: float, scale: float, title: str = "") -> str:
    """The text written on a frame: the title, the time and the magnification."""
    head = f"{title}\n" if title else ""
    return f"{head}t = {t:.2f} s    deformation × {scale:g}"


def encoder() -> str:
    """'ffmpeg' (an MP4) when matplotlib finds it, else 'pillow' (a GIF)."""
    from matplotlib import animation

    return "ffmpeg" if animation.writers.is_available("ffmpeg") else "pillow"


def write_animation(stem: str, sf, scale: float, *, title: str = "", fps: float = 10.0, frames=None,
                    dpi: int = 80) -> str:
    """Render ``sf``'s frames (all, or the indices ``frames``) to ``stem``.mp4 or ``stem``.gif; the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    kind = encoder()
    path = stem + (".mp4" if kind == "ffmpeg" else ".gif")
    idx = list(range(sf.times.size)) if frames is None else list(frames)
    limits = _limits(p for i in idx for p in frame_polygons(sf, i, scale).values())
    fig, ax = _figure(plt)
    writer = (animation.FFMpegWriter if kind == "ffmpeg" else animation.PillowWriter)(fps=fps)
    kinds = {s.name: s.kind for s in sf.shapes}
    with atomic_file(path) as tmp:
        with writer.saving(fig, tmp, dpi):
            for i in idx:
                _draw(ax, frame_polygons(sf, i, scale), kinds, limits, caption(float(sf.times[i]), scale, title))
                writer.grab_frame()
    plt.close(fig)
    return path


def render_frame(xdmf_path: str, t: float, png_path: str, *, scale: float | None = None, title: str | None = None,
                 dpi: int = 110) -> float:
    """One frame of a field file (`nomo simulate --fields`) rendered to a PNG: the frame nearest ``t`` (s),
    deformation magnified by ``scale`` (default the file's magnification); the frame's time.

    Drawn from what the file holds (scenes.field_file.read_field_file), as ParaView would read it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from multibody.fields import CORNERS, BodyShape
    from scenes.field_file import read_field_file

    f = read_field_file(xdmf_path)
    i = int(np.argmin(np.abs(f["time"] - t)))
    s = f["magnification"] if scale is None else float(scale)
    polys, kinds = {}, {}
    for name, (geo, dfm) in f["frames"][i].items():
        cells = f["cells"][name]
        shape = BodyShape(name, geo, cells, CORNERS[cells.shape[1]], np.zeros((geo.shape[0], 3, 0)),
                          f["node_ids"][name], "box" if np.all(f["node_ids"][name] < 0) else "mesh")
        polys[name] = (geo.astype(float) + s * dfm)[shape.boundary_faces()]
        kinds[name] = shape.kind
    fig, ax = _figure(plt)
    _draw(ax, polys, kinds, _limits(polys.values()), caption(float(f["time"][i]), s, title or ""))
    with atomic_file(png_path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return float(f["time"][i])


def _figure(plt):
    fig = plt.figure(figsize=(6.4, 5.6))
    return fig, fig.add_subplot(projection="3d")


def _limits(polygon_sets) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the box around every drawn point, 5 % margin; an axis spans at least 20 % of the longest."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for polys in polygon_sets:
        pts = polys.reshape(-1, 3)
        lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    centre = 0.5 * (lo + hi)
    half = 0.5 * np.maximum(hi - lo, 0.2 * max(float((hi - lo).max()), 1e-9)) * 1.05
    return centre - half, centre + half


def _draw(ax, polys_by_body: dict, kinds: dict, limits, text: str) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    lo, hi = limits
    ax.cla()
    for name, polys in polys_by_body.items():
        ax.add_collection3d(Poly3DCollection(polys, facecolors=_shade(polys, COLOURS[kinds[name]]),
                                             edgecolors=(0, 0, 0, 0.15), linewidths=0.2))
    for a, set_lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        set_lim(lo[a], hi[a])
    ax.set_box_aspect(tuple(hi - lo), zoom=1.1)    # equal scales on the three axes
    ax.locator_params(nbins=4)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=25, azim=-35)
    ax.set_title(text, fontsize=9)


def _shade(polys: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """RGBA per face: the colour times 0.35 + 0.65 |n · light| (n the face's unit normal)."""
    n = np.cross(polys[:, 1] - polys[:, 0], polys[:, 2] - polys[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    k = 0.35 + 0.65 * np.abs(n @ LIGHT)
    rgba = np.ones((polys.shape[0], 4))
    rgba[:, :3] = np.clip(k[:, None] * colour[None, :], 0, 1)
    return rgba
