"""cm-play's start of episodes (``rl/playback.py``): every world at frame 0 of the chosen
trajectory, on the reference, and back there when its episode ends; on Pick-Box-From-Table
the box rests on the table top and the first video frame shows the robot, the table and the
box (segmentation rendering)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from render_helpers import pixel_roots

from contactmimic.cli.video import video_camera
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.registry import get_task
from contactmimic.rl.playback import ClipPlayback, PlayTrajectory, clip_start
from contactmimic.rl.policy_loader import PlaySettings, env_cfg_for_run

TASK = "Pick-Box-From-Table"
TABLE_TOP_Z, BOX_HALF_HEIGHT = 0.55, 0.10


@pytest.fixture(scope="module")
def env() -> ManagerBasedRLEnv:
    """The env cm-play builds for a run of Pick-Box-From-Table (two worlds)."""
    cfg = env_cfg_for_run(get_task(TASK), {"task": TASK}, PlaySettings(num_envs=2))
    assert cfg.commands["motion"].p_remove > 0 and cfg.commands["motion"].p_flip > 0
    return ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")


def entity_pixels(env: ManagerBasedRLEnv, cam: mujoco.MjvCamera) -> dict[str, np.ndarray]:
    """Per entity (robot, table, box): the (row, col) pixels of world 0 its geoms cover in a
    320 x 240 frame seen from ``cam``, as the video renders it."""
    m, roots = env.mj_model, pixel_roots(env, cam)
    bodies = {"robot": env.robot.root_body_id,
              **{name: env.scene[name].body_id for name in ("table", "box")}}
    return {name: np.argwhere(roots == m.body_rootid[b]) for name, b in bodies.items()}


def test_every_world_starts_at_the_first_frame_with_the_box_on_the_table(env) -> None:
    cmd = env.command_manager.get_term("motion")
    for seed in range(3):  # whatever the training draws would be, the clip as authored
        torch.manual_seed(seed)
        ClipPlayback(env, task=TASK).start()
        assert cmd.time_steps.tolist() == [0, 0] and cmd.clip_index.tolist() == [0, 0]
        assert not cmd.removed.any() and not cmd.flip.any()
    box, table = env.scene["box"], env.scene["table"]
    torch.testing.assert_close(box.pos_w[:, 2], torch.full((2,), TABLE_TOP_Z + BOX_HALF_HEIGHT),
                               atol=2e-3, rtol=0)
    torch.testing.assert_close(table.pos_w, table.default_pose[:3].expand(2, 3))
    torch.testing.assert_close(env.robot.joint_pos[0], cmd.joint_pos[0], atol=1e-5, rtol=0)

    pixels = entity_pixels(env, video_camera(env))  # the video's first frame
    for name in ("robot", "table", "box"):
        assert len(pixels[name]) > 300, name  # each of them is in the picture


def test_a_world_whose_episode_ends_starts_again_at_the_first_frame(env) -> None:
    cmd = env.command_manager.get_term("motion")
    playback = ClipPlayback(env, task=TASK)
    obs = playback.start()
    zeros = torch.zeros(env.num_envs, env.num_actions)
    obs, _, dones, _ = env.step(zeros)
    assert not dones.any()
    obs = playback.after_step(obs, dones)
    assert cmd.time_steps.tolist() == [1, 1]
    # world 1 falls: its pelvis 0.5 m below the reference ends the episode in the next step
    world1 = torch.tensor([False, True])
    env.sim.qpos[1, 2] -= 0.5
    env.refresh_after_state_write(world1)
    obs, _, dones, _ = env.step(zeros)
    assert dones.tolist() == [False, True]
    fallen = obs["actor"][1].clone()  # what the env's own reset gave world 1
    obs = playback.after_step(obs, dones)
    assert cmd.time_steps.tolist() == [2, 0]  # world 0 goes on, world 1 starts again
    assert int(env.episode_length_buf[1]) == 0 and int(env.episode_length_buf[0]) == 2
    assert not cmd.removed.any() and not cmd.flip.any() and int(cmd.clip_index[1]) == 0
    torch.testing.assert_close(env.robot.joint_pos[1], cmd.joint_pos[1], atol=1e-5, rtol=0)
    assert not torch.equal(obs["actor"][1], fallen)  # the next action sees the restart


def test_far_keypoints_and_a_removed_object(env) -> None:
    cmd = env.command_manager.get_term("motion")
    ClipPlayback(env, PlayTrajectory(far=True), TASK).start()
    assert cmd.clip_index.tolist() == [cmd.eval_far_index] * 2 and cmd.eval_far_index > 0
    assert cmd.time_steps.tolist() == [0, 0]
    torch.testing.assert_close(env.robot.joint_pos, cmd.joint_pos, atol=1e-5, rtol=0)
    ClipPlayback(env, PlayTrajectory(removed=True), TASK).start()
    assert cmd.removed.all()
    for name in ("box", "table"):  # removal parks both, out of reach
        assert float(env.scene[name].pos_w[0].norm()) > 5.0
    assert float(cmd.contact_command.max()) == 0.0


def test_a_trajectory_the_task_lacks_is_one_error(tracking_env) -> None:
    with pytest.raises(ContactMimicError, match=r"Track-Stand-Squat has no contact command"):
        clip_start(tracking_env, PlayTrajectory(removed=True), "Track-Stand-Squat")
    clip_start(tracking_env)  # the near start is every task's
