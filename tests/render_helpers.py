"""Segmentation rendering of world 0 as the videos render it, for tests that check what a
frame shows."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from contactmimic.cli.video import open_renderer


def pixel_roots(env: Any, cam: mujoco.MjvCamera, height: int = 240,
                width: int = 320) -> np.ndarray:
    """(height, width): the root body of the geom world 0 shows at each pixel from ``cam``
    (geom groups 0-2, as ``cli/video.py``), -1 where no geom is seen."""
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = env.sim.qpos[0].numpy()
    if m.nmocap:
        d.mocap_pos[:] = env.sim.mocap_pos[0].numpy()
        d.mocap_quat[:] = env.sim.mocap_quat[0].numpy()
    mujoco.mj_forward(m, d)
    renderer = open_renderer(m, height, width)
    renderer.enable_segmentation_rendering()
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[0:3] = 1
    renderer.update_scene(d, camera=cam, scene_option=option)
    seg = renderer.render()
    renderer.close()
    ids, kinds = seg[..., 0], seg[..., 1]
    is_geom = (kinds == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
    roots = m.body_rootid[m.geom_bodyid][np.clip(ids, 0, m.ngeom - 1)]
    return np.where(is_geom, roots, -1)
