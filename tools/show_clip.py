"""Look at a clip: kinematic replay with its object (contact bodies highlighted red while
their label is on) to MP4, a PNG timeline of the contact labels, or a web page to scrub
it with its labels and far variant.

    python tools/show_clip.py data/humoto_clips/sit_and_squat.npz --video out.mp4 \
        --timeline out.png
    python tools/show_clip.py data/humoto_clips/kick_chair.npz --viewer [--port 8080]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from contactmimic.cli.video import open_renderer
from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip, load_clip
from contactmimic.robots.g1 import constants as g1
from contactmimic.viewer.clip_viewer import build_model, serve_clip, set_frame
from contactmimic.viewer.server import DEFAULT_HOST, DEFAULT_PORT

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


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("clip", type=Path)
    p.add_argument("--video", type=Path, default=None)
    p.add_argument("--timeline", type=Path, default=None)
    p.add_argument("--viewer", action="store_true", help="serve a web page to scrub the clip")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help="viewer address (default: this machine only; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT)
    args = p.parse_args()
    try:
        if args.viewer:
            return serve_clip(args.clip, args.host, args.port)
        clip = load_clip(args.clip, expected_joint_names=g1.JOINT_NAMES)
        if args.video:
            print(f"wrote {render_video(clip, args.video)}")
        if args.timeline:
            print(f"wrote {plot_timeline(clip, args.timeline)}")
    except ContactMimicError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
