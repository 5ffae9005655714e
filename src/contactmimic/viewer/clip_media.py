"""A clip as media: a kinematic replay with its object to MP4 (contact bodies highlighted
red while their label is on) and a PNG timeline of its contact labels
(``tools/show_clip.py``, ``tools/make_clips.py``)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from contactmimic.cli.video import open_renderer
from contactmimic.motion.clip import MotionClip
from contactmimic.robots.g1 import constants as g1
from contactmimic.viewer.clip_viewer import build_model, set_frame

HIGHLIGHT = np.array([0.9, 0.1, 0.1, 1.0], dtype=np.float32)


def render_video(clip: MotionClip, out: Path, width: int = 640, height: int = 480) -> Path:
    import imageio.v2 as imageio

    m, obj = build_model(clip)
    d = mujoco.MjData(m)
    renderer = open_renderer(m, height, width)
    body_geoms = {
        b: [
            g
            for g in range(m.ngeom)
            if m.geom_bodyid[g] == m.body(b).id and m.geom_group[g] == g1.VISUAL_GROUP
        ]
        for b in clip.contact_body_names
    }
    base_rgba = m.geom_rgba.copy()
    cam = mujoco.MjvCamera()
    cam.lookat[:] = clip.root_pos[0] + np.array([0.3, 0.0, -0.2])
    cam.distance, cam.azimuth, cam.elevation = 3.2, 140.0, -20.0
    command = clip.contact_command
    out.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(out, fps=clip.fps, codec="libx264", macro_block_size=16) as w:
        for t in range(clip.num_frames):
            m.geom_rgba[:] = base_rgba
            for b, name in enumerate(clip.contact_body_names):
                if command[t, b]:
                    m.geom_rgba[body_geoms[name]] = HIGHLIGHT
            set_frame(m, d, clip, t, obj)
            renderer.update_scene(d, camera=cam)
            w.append_data(renderer.render())
    return out


def plot_timeline(clip: MotionClip, out: Path) -> Path:
    """Rows: contact bodies; columns: time; colour: the part each body touches."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    labels = clip.contact_labels
    parts = list(clip.object_part_names) or ["(none)"]
    nb = len(clip.contact_body_names)
    grid = np.zeros((nb, clip.num_frames))
    if labels is not None:
        for p in range(labels.shape[2]):
            grid[labels[:, :, p].T.astype(bool)] = p + 1
    colors = ["#f2f2f2", "#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd"]
    cmap = ListedColormap(colors[: len(parts) + 1])
    fig, ax = plt.subplots(figsize=(10, 0.35 * nb + 1.6))
    t_end = (clip.num_frames - 1) / clip.fps
    ax.imshow(
        grid,
        aspect="auto",
        interpolation="nearest",
        cmap=cmap,
        vmin=0,
        vmax=len(parts),
        extent=(0.0, t_end, nb - 0.5, -0.5),
    )
    ax.set_yticks(range(nb), [b.replace("_link", "") for b in clip.contact_body_names])
    ax.set_xlabel("time (s)")
    variant = clip.metadata.get("variant", "")
    name = clip.metadata.get("name", out.stem)
    ax.set_title(f"{name}: contact labels ({variant}) on {clip.object_name or 'no object'}")
    handles = [plt.Rectangle((0, 0), 1, 1, color=colors[i + 1]) for i in range(len(parts))]
    ax.legend(handles, parts, loc="upper right", fontsize=8, title="part")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
