"""A clip as media: a kinematic replay with its object to MP4 (contact bodies highlighted
red while their label is on) and a PNG timeline of its contact labels
(``tools/show_clip.py``, ``tools/make_clips.py``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from contactmimic.motion.clip import MotionClip
from contactmimic.retarget.labels import runs
from contactmimic.robots.g1 import constants as g1
from contactmimic.utils.render import open_renderer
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
    # imageio types get_writer as its base class, which lacks the ffmpeg writer's calls
    # Any: imageio's writer
    w: Any = imageio.get_writer(out, fps=clip.fps, codec="libx264", macro_block_size=16)
    with w:
        for t in range(clip.num_frames):
            m.geom_rgba[:] = base_rgba
            for b, name in enumerate(clip.contact_body_names):
                if command[t, b]:
                    m.geom_rgba[body_geoms[name]] = HIGHLIGHT
            set_frame(m, d, clip, t, obj)
            renderer.update_scene(d, camera=cam)
            w.append_data(renderer.render())
    return out


TIMELINE_COLORS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b")
"""Bar colour of each object part, in part order."""


def plot_timeline(clip: MotionClip, out: Path) -> Path:
    """One labelled row per contact body, time along x: a bar where the body is labelled
    in contact, coloured by the part it touches. Rows are separated by a gap and a rule, so
    neighbouring bodies labelled at the same time stay two bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = clip.contact_labels
    parts = list(clip.object_part_names) or ["(none)"]
    bodies = list(clip.contact_body_names)
    nb = len(bodies)
    dt = 1.0 / clip.fps
    fig, ax = plt.subplots(figsize=(10, 0.4 * nb + 1.6))
    for b in range(nb):
        ax.axhspan(b - 0.32, b + 0.32, color="#f2f2f2", lw=0)
        if labels is None:
            continue
        for p in range(labels.shape[2]):
            bars = [(s * dt, n * dt) for s, n in runs(labels[:, b, p].astype(bool))]
            if bars:
                ax.broken_barh(bars, (b - 0.32, 0.64), color=TIMELINE_COLORS[p % 6], lw=0)
    for y in np.arange(nb - 1) + 0.5:
        ax.axhline(y, color="#bbbbbb", lw=0.6)
    ax.set_ylim(nb - 0.5, -0.5)
    ax.set_xlim(0.0, clip.num_frames * dt)
    ax.set_yticks(range(nb), [b.replace("_link", "") for b in bodies])
    ax.set_xlabel("time (s)")
    variant = clip.metadata.get("variant", "")
    name = clip.metadata.get("name", out.stem)
    ax.set_title(f"{name}: contact labels ({variant}) on {clip.object_name or 'no object'}")
    handles = [plt.Rectangle((0, 0), 1, 1, color=TIMELINE_COLORS[i % 6])
               for i in range(len(parts))]
    ax.legend(handles, parts, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              title="part")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
