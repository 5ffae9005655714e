"""Contact conditioning with the real simulator on CPU: a commanded contact produces force,
removal of the object removes it, distances from the collision geometry, augmentations,
the command and the actor's keypoints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.registry import get_task
from contactmimic.tasks.contact.mdp import contact_terms

CLIPS = Path(__file__).resolve().parents[1] / "data" / "humoto_clips"
PELVIS, SEAT = 0, 0  # CONTACT_BODIES[0] is the pelvis; the chair's first part is the seat


@pytest.fixture(scope="module")
def sit_env() -> ManagerBasedRLEnv:
    cfg = get_task("Sit-And-Squat").env_cfg()
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}  # no pushes
    cfg.terminations = {}
    return ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")


def seat_frame(env: ManagerBasedRLEnv) -> int:
    cmd = env.command_manager.get_term("motion")
    seated = np.flatnonzero(cmd.clip.contact_labels[:, PELVIS, SEAT])
    return int(seated[len(seated) // 2])


def hold_reference_pose(env: ManagerBasedRLEnv, frame: int, removed: list[bool]) -> None:
    """Both worlds on the reference frame (no noise), world i's chair parked if removed[i]."""
    cmd = env.command_manager.get_term("motion")
    env.reset()
    for i, gone in enumerate(removed):
        world = torch.arange(env.num_envs) == i
        cmd.start_episode(world, frame, removed=gone)
    env.refresh_after_state_write(torch.ones(env.num_envs, dtype=torch.bool))


def test_pelvis_pressed_on_seat_makes_contact_and_removal_clears_it(sit_env) -> None:
    env = sit_env
    cmd = env.command_manager.get_term("motion")
    hold_reference_pose(env, seat_frame(env), removed=[False, True])
    env.robot.set_joint_targets(cmd.joint_pos)
    for _ in range(5):  # 0.1 s: the pelvis settles onto the seat
        env.sim.step()
    chair = env.scene["chair"]
    force = chair.force()[:, PELVIS, SEAT]
    assert force[0] > 1.0, force  # a commanded contact produces force > 1 N
    assert chair.in_contact()[0, PELVIS, SEAT]
    assert chair.impulse(env.step_dt)[0, PELVIS, SEAT] > 0.0
    assert force[1] == 0.0 and not chair.in_contact()[1].any()
    assert torch.equal(env.scene.contacts.force(), chair.force())  # the scene's one object
    # the command: label on where the object is, off where it was removed
    assert cmd.contact_command[0, PELVIS] == 1.0 and cmd.contact_command[1].sum() == 0.0


def test_env_distance_from_the_body_origin_and_from_the_geometry(sit_env) -> None:
    """d(b, p) as the paper defines it (the reward's default) is the distance of body b's
    origin from part p's surface: for the seated pelvis over the seat box, its height above
    the seat's top face (~0.19 m). The geometry kind is the gap of the pelvis capsule, under
    1 cm there. Both are large for a parked chair and follow a state write at once."""
    env = sit_env
    frame = seat_frame(env)
    hold_reference_pose(env, frame, removed=[False, True])
    chair = env.scene["chair"]
    d = contact_terms.body_part_distance(env)  # (N, B, P), origin
    assert d.shape == (2, len(chair.contact_bodies), len(chair.part_names))
    (seat,) = chair.cfg.part("seat")  # an axis-aligned box, the chair unrotated
    centre = chair.pos_w[0] + torch.tensor(seat.pos)
    half = torch.tensor(seat.padded_size)
    pelvis = env.sim.xpos[0, chair.contact_body_ids[PELVIS]]
    assert ((pelvis[:2] - centre[:2]).abs() < half[:2]).all()  # over the seat
    by_hand = pelvis[2] - (centre[2] + half[2])
    assert 0.1 < by_hand < 0.3
    assert d[0, PELVIS, SEAT] == pytest.approx(float(by_hand), abs=1e-5)
    gap = contact_terms.body_part_distance(env, "geometry")
    assert 0.0 <= gap[0, PELVIS, SEAT] <= 0.01
    assert d[1, PELVIS, SEAT] > 5.0 and gap[1, PELVIS, SEAT] > 5.0  # parked 10 m under
    hold_reference_pose(env, 0, removed=[False, False])  # standing in front of the chair
    assert contact_terms.body_part_distance(env)[0, PELVIS, SEAT] > 0.3
    assert contact_terms.body_part_distance(env, "geometry")[0, PELVIS, SEAT] > 0.05
    with pytest.raises(ContactMimicError, match="unknown distance kind 'surface'"):
        env.scene.contacts.distance("surface")


def test_augmentations_and_override(sit_env) -> None:
    env = sit_env
    cmd = env.command_manager.get_term("motion")
    frame = seat_frame(env)
    hold_reference_pose(env, frame, removed=[False, False])
    assert cmd.contact_command[:, PELVIS].tolist() == [1.0, 1.0]
    cmd.flip[0] = True  # near keypoints + flip = label off
    assert cmd.contact_command[:, PELVIS].tolist() == [0.0, 1.0]
    cmd.flip[0] = False
    cmd.set_contact_override(0.0, ["pelvis"])
    assert cmd.contact_command[:, PELVIS].tolist() == [0.0, 0.0]
    cmd.set_contact_override(None)
    assert cmd.contact_command[:, PELVIS].tolist() == [1.0, 1.0]


@pytest.fixture(scope="module")
def box_env() -> ManagerBasedRLEnv:
    torch.manual_seed(0)
    return ManagerBasedRLEnv(get_task("Pick-Up-Box").env_cfg(), num_envs=64, device="cpu")


def test_variant_probabilities_at_reset(box_env) -> None:
    """The removed and far shares over 24 resets of the 64 worlds (1536 draws) within 3.5
    binomial standard errors of what the probabilities give: removed 0.8 * 0.3 = 0.24 (SE
    0.011), far 0.8 * 0.7 * 0.3 = 0.168 (SE 0.0095); a draw that forgets the stand or the
    removed worlds (0.3, 0.24) is 5 SE or more away."""
    env = box_env
    cmd = env.command_manager.get_term("motion")
    resets, removed, far = 24, 0.0, 0.0
    for _ in range(resets):
        env.reset()
        assert not (cmd.removed & (cmd.clip_index >= 1)).any()
        removed += cmd.removed.float().mean().item() / resets
        far += (cmd.clip_index >= 1).float().mean().item() / resets
    draws = resets * env.num_envs
    for share, p in ((removed, 0.8 * 0.3), (far, 0.8 * 0.7 * 0.3)):  # stand 0.2, p_rem, p_far
        assert abs(share - p) < 3.5 * math.sqrt(p * (1 - p) / draws), (share, p)
    # a removed free box is parked far away, resting on the floor
    pos, _ = cmd.object_pose_w
    assert (pos[cmd.removed, 0] > 50.0).all() and (pos[~cmd.removed, 0] < 5.0).all()
    # the frame buffer follows time step and clip through a reset, a command update (what
    # rewards and terminations read mid-step) and a whole step; far worlds read the far
    # clip's rows of the stacked reference arrays
    def assert_frame_current() -> None:
        expected = cmd.time_steps + cmd.clip_index * cmd.num_frames
        assert torch.equal(cmd.frame, expected)
        assert torch.equal(cmd.joint_pos, cmd.ref_joint_pos[expected])

    assert (cmd.clip_index >= 1).any()
    assert_frame_current()
    before = cmd.time_steps.clone()
    env.command_manager.compute(env.step_dt)
    advanced = (before + 1).clamp(max=cmd.num_frames - 1)
    assert cmd.stand.any()  # stand episodes hold frame 0
    assert torch.equal(cmd.time_steps, torch.where(cmd.stand, 0, advanced))
    assert_frame_current()
    env.step(torch.zeros(env.num_envs, env.num_actions))
    assert_frame_current()


def test_training_mix_counts_the_episodes_started(box_env) -> None:
    """``Mix/<kind>`` is the share of each kind among the episodes started in a log window,
    ``episodes_started`` the run's counts, and the configured shares follow from
    stand_ratio, p_remove, p_far and p_flip (here 0.2, 0.3, 0.3, 0.2)."""
    env = box_env
    cmd = env.command_manager.get_term("motion")
    cmd.window_logs()  # close the window of the env's first reset
    before = cmd.episodes_started.clone()
    mask = torch.zeros(env.num_envs, dtype=torch.bool)
    mask[:10] = True
    env.reset_worlds(mask)
    moving = ~cmd.removed[:10] & ~cmd.stand[:10]
    kinds = {"removed": cmd.removed[:10], "stand": cmd.stand[:10],
             "near_on": moving & (cmd.clip_index[:10] == 0) & ~cmd.flip[:10],
             "far_on": moving & (cmd.clip_index[:10] > 0) & cmd.flip[:10]}
    assert not (cmd.stand & (cmd.removed | cmd.flip | (cmd.clip_index > 0))).any()
    logs = {k: v for k, v in cmd.window_logs().items() if k.startswith("Mix/")}
    assert sum(float(v) for v in logs.values()) == pytest.approx(1.0)
    for k, v in kinds.items():
        assert float(logs[f"Mix/{k}"]) == pytest.approx(float(v.sum()) / 10)
    assert float((cmd.episodes_started - before).sum()) == 10
    again = cmd.window_logs()  # no episode started since: the last shares again
    assert all(float(again[k]) == float(v) for k, v in logs.items())
    mix = cmd.configured_mix()
    assert mix["stand"] == pytest.approx(0.2)
    assert mix["removed"] == pytest.approx(0.8 * 0.3)
    assert mix["far_on"] == pytest.approx(0.8 * 0.7 * 0.3 * 0.2)
    assert mix["near_on"] == pytest.approx(0.8 * 0.7 * 0.7 * 0.8)
    assert sum(mix.values()) == pytest.approx(1.0)


def test_each_far_episode_draws_one_variant_and_sees_its_keypoints(box_env) -> None:
    """The three far variants (5 / 7.5 / 10 cm) are drawn about equally often at reset
    (fixed seed), and a far world's keypoint observation is that variant's clip, read from
    its file, around the robot."""
    from contactmimic.motion.clip import load_clip
    from contactmimic.motion.far_variants import far_clip_paths
    from contactmimic.tasks.tracking.mdp import observations
    from contactmimic.utils.math import quat_apply_inverse

    env = box_env
    cmd = env.command_manager.get_term("motion")
    assert cmd.far_inflations_m == pytest.approx((0.05, 0.075, 0.10))
    assert cmd.far_inflations_m[cmd.eval_far_index - 1] == pytest.approx(0.075)
    p_remove, p_far, stand_ratio = cmd.draw.p_remove, cmd.draw.p_far, cmd.draw.stand_ratio
    cmd.draw.p_remove, cmd.draw.p_far, cmd.draw.stand_ratio = 0.0, 1.0, 0.0
    try:
        torch.manual_seed(0)
        drawn = []
        for _ in range(4):
            env.reset()
            drawn.append(cmd.clip_index.clone())
        counts = torch.bincount(torch.cat(drawn), minlength=4).tolist()
        assert counts[0] == 0  # p_far 1: every world follows a far variant
        assert all(50 <= c <= 120 for c in counts[1:]), counts  # 256 draws, ~85 each
        clips = [load_clip(f) for f in far_clip_paths(CLIPS / "pick_up_box.npz")]
        assert len(clips) == 3
        idx = clips[0].body_indices(list(cmd.clip_body_names))
        seen = observations.motion_keypoints_b(env, "motion").view(env.num_envs, -1, 3)
        for w in range(env.num_envs):
            k, t = int(cmd.clip_index[w]), int(cmd.time_steps[w])
            ref = torch.as_tensor(clips[k - 1].body_pos_w[t, idx])
            want = quat_apply_inverse(cmd.robot_anchor_quat_w[w].expand(len(idx), 4),
                                      ref - cmd.robot_anchor_pos_w[w])
            torch.testing.assert_close(seen[w], want, atol=1e-5, rtol=0)
        # the variants really differ where the hands hold the box (the far hands keep off)
        t = int(np.flatnonzero(cmd.clip.contact_command.any(-1))[0]) + 20
        gap = [np.linalg.norm(c.body_pos_w[t] - clips[0].body_pos_w[t], axis=-1).max()
               for c in clips[1:]]
        assert min(gap) > 0.01, gap
    finally:
        cmd.draw.p_remove, cmd.draw.p_far, cmd.draw.stand_ratio = p_remove, p_far, stand_ratio
        env.reset()


def test_actor_keypoints_show_the_offset_from_the_reference(sit_env) -> None:
    """A robot standing 10 cm beside its reference sees every keypoint 10 cm away from
    where its own body is (the relative keypoints, re-expressed around it, do not)."""
    from contactmimic.tasks.tracking.mdp import observations

    env = sit_env
    cmd = env.command_manager.get_term("motion")
    hold_reference_pose(env, 0, removed=[False, False])
    shift = torch.tensor([0.10, 0.0, 0.0])
    world1 = torch.tensor([False, True])
    root = env.robot.root_pos_w.clone()
    env.robot.write_root_state(world1, root + shift, env.robot.root_quat_w.clone(),
                               torch.zeros(2, 3), torch.zeros(2, 3))
    env.refresh_after_state_write(world1)
    own = observations.robot_body_pos_b(env, "motion").view(2, -1, 3)
    seen = observations.motion_keypoints_b(env, "motion").view(2, -1, 3)
    offset = (seen - own).norm(dim=-1)
    assert torch.allclose(offset[0], torch.zeros_like(offset[0]), atol=2e-3)  # on the reference
    assert torch.allclose(offset[1], torch.full_like(offset[1], 0.10), atol=2e-3)
    rel = observations.motion_keypoints_relative_b(env, "motion").view(2, -1, 3)
    assert (rel[1] - own[1]).norm(dim=-1).max() < 2e-3
    assert cmd.frame[1] == 0
