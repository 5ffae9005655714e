"""Episode starts clear of the object (``sim/start_clearance.py``), on the real backend (CPU):
Sit-And-Squat's sampled starts no longer press the chair with kilonewtons in their first
control step, the separation moves exactly the penetrating worlds of the mask, its kernels
give bit for bit what the torch form gave, and a step without a reset runs none of it."""

from __future__ import annotations

import dataclasses

import pytest
import torch
import warp as wp

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task
from contactmimic.sim.start_clearance import StartClearance, StartClearanceCfg
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand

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


# ---------------------------------------------------------------------- the kernels vs torch
class TorchClearance:
    """The clearance as torch computed it before its kernels (``torch.scatter_reduce_`` over
    the whole contact buffer, every entry past ``nacon`` masked out): what the kernels of
    ``sim/contact_kernels.py`` must reproduce bit for bit."""

    def __init__(self, new: StartClearance) -> None:
        sim, m = new.sim, new.sim.mj_model
        self.sim, self.cfg, self.robot = sim, new.cfg, new.robot
        root_of_geom = torch.as_tensor(m.body_rootid[m.geom_bodyid])
        self.robot_geom = root_of_geom == new.robot.root_body_id
        side = wp.to_torch(new._side)
        self.object_geom = side == 2
        self.weight = self.robot_geom.float()[None, :, None]
        self.index = torch.arange(sim.naconmax)
        self.shift_m = new.shift_m.clone()

    def _contacts(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        sim = self.sim
        geom = sim.contact_geom.long().clamp(min=0).view(-1)
        robot = self.robot_geom.index_select(0, geom).view(-1, 2)
        obj = self.object_geom.index_select(0, geom).view(-1, 2)
        robot_first = robot[:, 0] & obj[:, 1]
        robot_second = obj[:, 0] & robot[:, 1]
        pair = (self.index < sim.nacon) & (robot_first | robot_second)
        depth = torch.where(pair, (-sim.contact_dist).clamp(min=0.0), 0.0)
        normal = sim.contact_frame[:, 0]
        normal = torch.where(robot_second[:, None], normal, -normal)
        return depth, normal, sim.contact_worldid.long().clamp(0, sim.num_worlds - 1)

    def penetrating(self) -> torch.Tensor:
        depth, _, world = self._contacts()
        deepest = torch.zeros(self.sim.num_worlds)
        return deepest.scatter_reduce_(0, world, depth, reduce="amax") > 0.0

    def separating_shift(self) -> torch.Tensor:
        depth, normal, world = self._contacts()
        want = torch.where((depth > 0.0)[:, None], (depth + self.cfg.margin_m)[:, None] * normal,
                           0.0)
        index = world[:, None].expand(-1, 3)
        n = self.sim.num_worlds
        up = torch.zeros(n, 3).scatter_reduce_(0, index, want.clamp(min=0.0), reduce="amax")
        down = torch.zeros(n, 3).scatter_reduce_(0, index, want.clamp(max=0.0), reduce="amin")
        shift = up + down
        shift[:, 2].clamp_(min=0.0)
        return shift

    def separate(self, env_mask: torch.Tensor) -> torch.Tensor:
        sim, a = self.sim, self.robot.root_qpos_adr
        buffer = (sim.nacon, sim.contact_geom, sim.contact_worldid, sim.contact_dist,
                  sim.contact_frame)
        kept = [t.clone() for t in buffer]
        sim.pose_kinematics()
        total = torch.zeros(sim.num_worlds, 3)
        for _ in range(self.cfg.passes):
            sim.detect_contacts()
            shift = torch.where(env_mask[:, None], self.separating_shift(), 0.0)
            sim.qpos[:, a : a + 3] += shift
            sim.geom_xpos.add_(shift[:, None] * self.weight)
            total += shift
        sim.detect_contacts()
        self.shift_m.copy_(torch.where(env_mask, total.norm(dim=-1), self.shift_m))
        still = env_mask & self.penetrating()
        for k, live in zip(kept, buffer, strict=True):
            live.copy_(k)
        return still


def _noisy_seated_starts(env: ManagerBasedRLEnv, seed: int) -> torch.Tensor:
    """Half the worlds on the seated frame with ±0.35 rad of joint noise and the pelvis up
    to 4 cm into the seat (real penetrations, several contacts a world), the others
    standing at frame 0 with the same noise, a physics step's contacts in the buffer;
    returns the seated mask."""
    gen = torch.Generator().manual_seed(seed)
    seated = torch.arange(env.num_envs) % 2 == 0
    _on_reference(env, seated)
    q = env.sim.qpos
    start = q.clone()
    env.sim.step()  # a step's contacts in the buffer, as after a control step
    idx = env.robot.joint_qpos_idx
    start[:, idx] += (torch.rand(env.num_envs, len(idx), generator=gen) * 2 - 1) * 0.35
    z = env.robot.root_qpos_adr + 2
    start[seated, z] -= torch.rand(int(seated.sum()), generator=gen) * 0.04
    q.copy_(start)
    return seated


def _live_buffer(sim) -> list[torch.Tensor]:
    n = int(sim.nacon[0])
    return [sim.nacon.clone(), *(t[:n].clone() for t in (
        sim.contact_geom, sim.contact_worldid, sim.contact_dist, sim.contact_frame))]


@pytest.mark.parametrize("seed", [0, 1])
def test_kernels_match_the_torch_clearance_bit_for_bit(env: ManagerBasedRLEnv, seed: int,
                                                      monkeypatch) -> None:
    _noisy_seated_starts(env, seed)
    clearance = motion_command(env).start_clearance
    assert clearance is not None
    monkeypatch.setattr(clearance, "use_host_detection", False)  # the reference's detector
    reference = TorchClearance(clearance)
    sim = env.sim
    mask = torch.ones(env.num_envs, dtype=torch.bool)
    mask[[2, 3]] = False  # a seated and a standing world not being reset
    step_contacts = _live_buffer(sim)
    qpos = sim.qpos.clone()

    sim.pose_kinematics()
    sim.detect_contacts()  # the noisy state's own contacts
    assert reference.penetrating()[::2].sum() >= 2  # real penetrations to clear
    assert torch.equal(clearance.penetrating(), reference.penetrating())
    buffer = _live_buffer(sim)
    assert not all(torch.equal(a, b) for a, b in zip(buffer[1:], step_contacts[1:], strict=False))

    sim.qpos.copy_(qpos)
    still_ref = reference.separate(mask)
    qpos_ref, xpos_ref = sim.qpos.clone(), sim.geom_xpos.clone()
    moved = (qpos_ref != qpos).any(dim=-1)
    assert moved.sum() >= 2 and not moved[[2, 3]].any()
    sim.qpos.copy_(qpos)
    still = clearance.separate(mask)

    assert torch.equal(still, still_ref)
    assert torch.equal(sim.qpos, qpos_ref)
    assert torch.equal(sim.geom_xpos, xpos_ref)
    assert torch.equal(clearance.shift_m, reference.shift_m)
    for t, kept in zip(_live_buffer(sim), buffer, strict=True):
        assert torch.equal(t, kept)  # the step's contacts are back


def test_no_reset_runs_no_clearance(env: ManagerBasedRLEnv, monkeypatch) -> None:
    _noisy_seated_starts(env, 2)
    clearance = motion_command(env).start_clearance
    assert clearance is not None
    sim = env.sim
    sim.pose_kinematics()  # the geom poses of the state, as the clearance's pass makes them
    qpos, xpos, buffer = sim.qpos.clone(), sim.geom_xpos.clone(), _live_buffer(sim)
    shift, on_reference = clearance.shift_m.clone(), clearance.on_reference.clone()
    calls = []
    monkeypatch.setattr(sim, "launch", lambda name, fn: calls.append(name))
    nobody = torch.zeros(env.num_envs, dtype=torch.bool)

    clearance.apply(nobody, motion_command(env).write_reference_state_without_noise)

    assert calls == []  # the CPU skips it all
    monkeypatch.undo()
    still = clearance.separate(nobody)  # a card's path: it runs, masked
    assert not still.any()
    assert torch.equal(sim.qpos, qpos) and torch.equal(sim.geom_xpos, xpos)
    assert torch.equal(clearance.shift_m, shift)
    assert torch.equal(clearance.on_reference, on_reference)
    for t, kept in zip(_live_buffer(sim), buffer, strict=True):
        assert torch.equal(t, kept)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_c_engines_detection_clears_as_mujoco_warps_does(env: ManagerBasedRLEnv,
                                                             seed: int) -> None:
    """With MuJoCo's C physics the clearance detects with MuJoCo's own collision, on the
    cleared worlds only: the same worlds move, by the same shift within 5 mm, the same
    worlds fall back, every cleared world is clear of the chair by mujoco-warp's detection
    afterwards, and the worlds outside the mask keep their state."""
    _noisy_seated_starts(env, seed)
    clearance = motion_command(env).start_clearance
    assert clearance is not None and clearance.host_detection
    sim = env.sim
    mask = torch.ones(env.num_envs, dtype=torch.bool)
    mask[[2, 3]] = False
    qpos = sim.qpos.clone()
    clearance.use_host_detection = False
    try:
        still_warp = clearance.separate(mask)
        qpos_warp, shift_warp = sim.qpos.clone(), clearance.shift_m.clone()
        sim.qpos.copy_(qpos)
        clearance.use_host_detection = True
        still = clearance.separate(mask)
        assert torch.equal(still, still_warp)
        assert torch.equal((sim.qpos != qpos).any(-1), (qpos_warp != qpos).any(-1))
        # the engines' narrowphases differ (normals, depths): measured up to 3.8 mm apart
        assert torch.allclose(clearance.shift_m, shift_warp, atol=5e-3)
        assert torch.equal(sim.qpos[~mask], qpos[~mask])
        sim.pose_kinematics()
        sim.detect_contacts()
        clear = mask & ~still
        assert not (clearance.penetrating() & clear).any()
    finally:
        clearance.use_host_detection = True
        sim.qpos.copy_(qpos)
