"""Offscreen rendering helpers with no torch: the renderer (one error line when GL is
missing) and the side-on camera placement of videos (``cli/video.py``, the deploy check)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError

_GL_HINT = (
    "set MUJOCO_GL=egl (GPU or Mesa's EGL, e.g. apt install libegl1 libgl1-mesa-dri) or "
    "MUJOCO_GL=osmesa (apt install libosmesa6) and rerun"
)


def open_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """An offscreen renderer, or one error line naming the GL setting to fix."""
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # no GL backend: MuJoCo raises several kinds
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        raise ContactMimicError(
            f"offscreen rendering failed with MUJOCO_GL={backend} ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else 'no message'}); {_GL_HINT}"
        ) from exc


DEFAULT_AZIMUTH = 135.0
"""Camera azimuth (degrees) of a task without an object."""
SIDE_OFFSET = 60.0
"""With an object: the camera looks this many degrees off the line from the robot to the
object, from the robot's side, so the object is never between the camera and the robot and
the contact is seen from the side."""


def side_azimuth(robot_xy: np.ndarray, object_xy: np.ndarray | None) -> float:
    """Camera azimuth (degrees): ``SIDE_OFFSET`` off the robot-to-object direction, or
    ``DEFAULT_AZIMUTH`` without an object (or with one parked out of reach)."""
    if object_xy is None:
        return DEFAULT_AZIMUTH
    v = np.asarray(object_xy, dtype=np.float64) - np.asarray(robot_xy, dtype=np.float64)
    if 1e-6 < np.linalg.norm(v) < 50.0:
        return float(np.degrees(np.arctan2(v[1], v[0]))) + SIDE_OFFSET
    return DEFAULT_AZIMUTH


def tracking_camera(body_id: int, distance: float = 3.0,
                    elevation: float = -15.0) -> mujoco.MjvCamera:
    """A camera following body ``body_id`` at ``DEFAULT_AZIMUTH``."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = body_id
    cam.distance = distance
    cam.elevation = elevation
    cam.azimuth = DEFAULT_AZIMUTH
    return cam


def write_mp4(path: Path, frames: Iterable[np.ndarray], fps: float) -> Path:
    """``frames`` (H, W, 3 uint8) as an H.264 MP4 at ``fps`` (imageio-ffmpeg)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # imageio types get_writer as its base class, which lacks the ffmpeg writer's calls
    # Any: imageio's writer
    writer: Any = imageio.get_writer(path, fps=fps, codec="libx264", quality=7,
                                     macro_block_size=16)
    with writer:
        for frame in frames:
            writer.append_data(frame)
    return path
