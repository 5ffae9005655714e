"""The video camera frames the robot: placed from the robot's side of the object, a board
in front of the robot no longer hides it (robot pixels counted by segmentation rendering)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from render_helpers import pixel_roots

from contactmimic.cli.video import video_camera
from contactmimic.registry import get_task


def robot_pixel_share(env, cam: mujoco.MjvCamera) -> float:
    """Share of a 320 x 240 frame of world 0 covered by the robot's own geoms."""
    robot_root = env.mj_model.body_rootid[env.robot.root_body_id]
    return float(np.mean(pixel_roots(env, cam) == robot_root))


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


def test_video_frames_show_a_sky_over_the_horizon() -> None:
    """The top fifth of a frame from the video camera is sky, not black."""
    from contactmimic.robots.g1 import robot_cfg
    from contactmimic.sim.scene import SceneCfg, build_scene_spec
    from contactmimic.utils.render import open_renderer, tracking_camera

    model = build_scene_spec(SceneCfg(robot=robot_cfg())).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = open_renderer(model, 240, 320)
    renderer.update_scene(data, camera=tracking_camera(model.body("pelvis").id))
    top = renderer.render()[: 240 // 5].astype(float)
    renderer.close()
    assert top.mean() > 60.0 and (top.mean(-1) > 30.0).mean() > 0.95
