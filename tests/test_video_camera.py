"""The video camera frames the robot: placed from the robot's side of the object, a board
in front of the robot no longer hides it (robot pixels counted by segmentation rendering)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from contactmimic.cli.video import open_renderer, video_camera
from contactmimic.registry import get_task


def robot_pixel_share(env, cam: mujoco.MjvCamera) -> float:
    """Share of a 320 x 240 frame of world 0 covered by the robot's own geoms."""
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = env.sim.qpos[0].numpy()
    if m.nmocap:
        d.mocap_pos[:] = env.sim.mocap_pos[0].numpy()
        d.mocap_quat[:] = env.sim.mocap_quat[0].numpy()
    mujoco.mj_forward(m, d)
    renderer = open_renderer(m, 240, 320)
    renderer.enable_segmentation_rendering()
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[0:3] = 1
    renderer.update_scene(d, camera=cam, scene_option=option)
    seg = renderer.render()
    renderer.close()
    ids, kinds = seg[..., 0], seg[..., 1]
    is_geom = (kinds == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
    robot_root = m.body_rootid[env.robot.root_body_id]
    of_robot = m.body_rootid[m.geom_bodyid] == robot_root
    return float(np.mean(is_geom & of_robot[np.clip(ids, 0, m.ngeom - 1)]))


@pytest.fixture(scope="module")
def whiteboard_env():
    spec = get_task("Wipe-Whiteboard")
    cfg = spec.env_cfg()
    cmd = cfg.commands["motion"]
    cfg.commands["motion"] = dataclasses.replace(cmd, p_remove=0.0)
    env = spec.make_env(cfg, num_envs=1, device="cpu")
    env.reset()
    return env


def test_first_frame_shows_the_robot_in_front_of_the_board(whiteboard_env) -> None:
    env = whiteboard_env
    cam = video_camera(env)
    assert robot_pixel_share(env, cam) > 0.02
    # the fixed camera of before looked through the board: the robot was mostly hidden
    cam.azimuth = 135.0
    assert robot_pixel_share(env, cam) < 0.015
