"""Episode starts clear of the object (``tasks/contact/mdp/start_clearance.py``), on the real
backend (CPU): Sit-And-Squat's sampled starts no longer press the chair with kilonewtons in their
first control step, and the separation moves exactly the penetrating worlds of the mask."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand
from contactmimic.tasks.contact.mdp.start_clearance import StartClearance, StartClearanceCfg

NUM_WORLDS = 16
CLEARED_ROUNDS = 128
"""Resets of every world with the clearance on: 2048 sampled starts."""
UNCLEARED_ROUNDS = 16
"""With it off: 256 starts, enough to meet the kilonewton starts (one in eight of them)."""
MAX_FIRST_STEP_FORCE_N = 2000.0
"""The most a cleared start may press the chair in its first control step (sum of |F| over
contact bodies and parts): about six times the robot's weight (33.3 kg, 327 N). A start
clear of the chair only lands on it and has its servos pull ±0.35 rad of joint noise back
toward the reference: 1.1 kN at most over this test's starts, 1.4 kN over 1677 others (CPU,
2026-12-21). Penetrating starts press it with 10-100 kN (118 kN at most over this test's
uncleared ones)."""
SEATED_FRAME = 215
"""A frame in the middle of the clip's pelvis-on-seat contact (frames 118-312)."""


@pytest.fixture(scope="module")
def env() -> ManagerBasedRLEnv:
    """Sit-And-Squat with the chair in every episode (no removal: a parked chair cannot be
    pressed, those starts would only dilute the sample)."""
    torch.manual_seed(0)
    cfg = get_task("Sit-And-Squat").env_cfg()
    motion = cfg.commands["motion"]
    cfg.commands["motion"] = dataclasses.replace(motion, p_remove=0.0)
    return ManagerBasedRLEnv(cfg, num_envs=NUM_WORLDS, device="cpu")


def motion_command(env: ManagerBasedRLEnv) -> ContactMotionCommand:
    return env.command_manager.term_of("motion", ContactMotionCommand)


def first_step_chair_forces(env: ManagerBasedRLEnv,
                            rounds: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(rounds * N,) the chair force of every world's first control step after a reset of
    all worlds, the action holding the reference joint positions, and whether the start
    frame has the pelvis on the seat in the reference."""
    cmd = motion_command(env)
    action = next(iter(env.action_manager.terms.values()))
    pelvis = cmd.body_names.index("pelvis")
    everyone = torch.ones(env.num_envs, dtype=torch.bool)
    forces, seated = [], []
    for _ in range(rounds):
        env.reset_worlds(everyone, log=False)
        env.refresh_observations()
        seated.append(cmd.orig_labels[cmd.time_steps, pelvis].amax(dim=-1) > 0)
        env.step((cmd.joint_pos - action.offset) / action.scale)
        forces.append(env.scene.contacts.force().sum(dim=(1, 2)))
    return torch.cat(forces), torch.cat(seated)


def test_sampled_starts_do_not_press_the_chair(env: ManagerBasedRLEnv) -> None:
    cmd = motion_command(env)
    assert cmd.start_clearance is not None  # on by default
    cleared, seated = first_step_chair_forces(env, CLEARED_ROUNDS)
    assert seated.float().mean() > 0.3  # the sample holds seated starts
    assert cleared.max() < MAX_FIRST_STEP_FORCE_N, (
        f"a cleared start pressed the chair with {cleared.max():.0f} N")
    clearance, cmd.start_clearance = cmd.start_clearance, None
    try:
        uncleared, _ = first_step_chair_forces(env, UNCLEARED_ROUNDS)
    finally:
        cmd.start_clearance = clearance
    assert uncleared.max() > 5 * MAX_FIRST_STEP_FORCE_N  # what the clearance prevents


def _on_reference(env: ManagerBasedRLEnv, seated: torch.Tensor) -> ContactMotionCommand:
    """Every world exactly on the reference: the ``seated`` ones at ``SEATED_FRAME``, the
    others at the first frame (standing, clear of the chair)."""
    cmd = motion_command(env)
    env.reset()
    cmd.start_episode(seated, SEATED_FRAME)
    cmd.start_episode(~seated, 0)
    env.refresh_after_state_write(torch.ones(env.num_envs, dtype=torch.bool))
    return cmd


def test_separation_moves_only_the_penetrating_worlds_of_the_mask(
        env: ManagerBasedRLEnv) -> None:
    sunk = torch.zeros(env.num_envs, dtype=torch.bool)
    sunk[[0, 1]] = True
    cmd = _on_reference(env, seated=sunk)
    clearance = cmd.start_clearance
    assert clearance is not None
    z = env.robot.root_qpos_adr + 2
    env.sim.qpos[sunk, z] -= 0.04  # the pelvis 4 cm into the seat
    mask = torch.ones(env.num_envs, dtype=torch.bool)
    mask[1] = False  # sunk, but not being reset
    before = env.sim.qpos.clone()

    still = clearance.separate(mask)

    assert not still.any()
    moved = (env.sim.qpos != before).any(dim=-1)
    assert moved.tolist() == [True] + [False] * (env.num_envs - 1)
    a = env.robot.root_qpos_adr
    shift = env.sim.qpos[0, a : a + 3] - before[0, a : a + 3]
    # up out of the seat, and a little back where the thighs meet its front edge
    assert 0.04 < shift[2] < 0.06 and shift[:2].norm() < 0.03
    assert torch.equal(env.sim.qpos[0, a + 3 :], before[0, a + 3 :])  # rigidly: only the root
    assert clearance.shift_m[0] == pytest.approx(float(shift.norm()))
    env.refresh_after_state_write(torch.ones(env.num_envs, dtype=torch.bool))
    env.sim.detect_contacts()
    assert clearance.penetrating().tolist() == [False, True] + [False] * (env.num_envs - 2)


def test_a_world_still_penetrating_starts_on_the_reference(env: ManagerBasedRLEnv) -> None:
    world0 = torch.zeros(env.num_envs, dtype=torch.bool)
    world0[0] = True
    cmd = _on_reference(env, seated=world0)
    reference = env.sim.qpos.clone()
    z = env.robot.root_qpos_adr + 2
    env.sim.qpos[0, z] -= 0.04
    env.sim.qpos[0, env.robot.joint_qpos_idx] += 0.2  # and a noisy pose
    no_passes = StartClearance(StartClearanceCfg(passes=0), env.sim, env.robot,
                               tuple(env.scene.objects.values()))

    no_passes.apply(world0, cmd.write_reference_state_without_noise)

    assert torch.allclose(env.sim.qpos, reference, atol=1e-6)
    assert no_passes.on_reference.tolist() == [1.0] + [0.0] * (env.num_envs - 1)
