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
            for shape, faces, (geo, dfm) in zip(sf.shapes, sf.faces, sf.frame(i))}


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
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    kind = encoder()
    path = stem + (".mp4" if kind == "ffmpeg" else ".gif")
    idx = list(range(sf.times.size)) if frames is None else list(frames)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i in idx:
        for polys in frame_polygons(sf, i, scale).values():
            pts = polys.reshape(-1, 3)
            lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    centre, half = 0.5 * (lo + hi), 0.5 * max(float((hi - lo).max()), 1e-9) * 1.05
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")
    writer = (animation.FFMpegWriter if kind == "ffmpeg" else animation.PillowWriter)(fps=fps)
    kinds = {s.name: s.kind for s in sf.shapes}
    with atomic_file(path) as tmp:
        with writer.saving(fig, tmp, dpi):
            for i in idx:
                ax.cla()
                for name, polys in frame_polygons(sf, i, scale).items():
                    ax.add_collection3d(Poly3DCollection(polys, facecolors=_shade(polys, COLOURS[kinds[name]]),
                                                         edgecolors=(0, 0, 0, 0.15), linewidths=0.2))
                for a, set_lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
                    set_lim(centre[a] - half, centre[a] + half)
                ax.set_box_aspect((1, 1, 1))
                ax.set_xlabel("x [m]")
                ax.set_ylabel("y [m]")
                ax.set_zlabel("z [m]")
                ax.view_init(elev=20, azim=-50)
                ax.set_title(caption(float(sf.times[i]), scale, title), fontsize=9)
                writer.grab_frame()
    plt.close(fig)
    return path


def _shade(polys: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """RGBA per face: the colour times 0.35 + 0.65 |n · light| (n the face's unit normal)."""
    n = np.cross(polys[:, 1] - polys[:, 0], polys[:, 2] - polys[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    k = 0.35 + 0.65 * np.abs(n @ LIGHT)
    rgba = np.ones((polys.shape[0], 4))
    rgba[:, :3] = np.clip(k[:, None] * colour[None, :], 0, 1)
    return rgba
