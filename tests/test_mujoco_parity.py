"""MuJoCo's C library (``SimCfg.physics = "mujoco"``) against mujoco-warp, several worlds at
once: from the same state under the same controls, the same joint positions, the same geom
pairs in contact and the same net contact force per pair, in the tracking scene,
Sit-And-Squat (chair) and Pick-Box-From-Table (table and box).

Tolerances, after 5 control steps (0.1 s, 20 substeps): the robot's joint and root
positions within 2e-3 (rad, m); a free object's position within 2e-2 m; per (world, geom
pair) net world-frame force within 1 N + 1% per component, every pair carrying more than
5 N in one engine in contact in the other. Measured on this code: robot <= 4.2e-4 (the tracking
scene's feet landing; <= 6e-5 in the contact scenes), the box 5.7e-3 m (a box the hands
hold with ~1 N lets go a substep earlier in one engine, then falls freely: its position is
the most sensitive quantity here), pair forces within 0.40 N per component (the tracking
scene's feet, 0.23% of their 175 N; 0.03 N in the contact scenes), so the force bound is 2.5x
the largest absolute and 4x the largest relative gap. The bounds leave room for the
differences by design:
mujoco-warp computes in float32 and MuJoCo in float64 (the state crosses over in float32
each control step), and the two solvers stop their iterations at different points, so a
pair's force may split differently between simultaneous contacts (hence per pair, not per
contact, and the small-force pairs left out of the pair match: a contact at the edge of the
margin may be found by one engine and not the other).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task

NUM_WORLDS = 3
STEPS = 5
ROBOT_ATOL = 2e-3
OBJECT_ATOL = 2e-2
FORCE_ATOL, FORCE_RTOL = 1.0, 0.01
PAIR_MIN_FORCE = 5.0
TASKS = ("Track-Stand-Squat", "Sit-And-Squat", "Pick-Box-From-Table")


def build(task: str, physics: str) -> ManagerBasedRLEnv:
    cfg = get_task(task).env_cfg()
    cfg.sim.physics = physics
    for group in cfg.observations.values():
        group.enable_corruption = False
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    return ManagerBasedRLEnv(cfg, num_envs=NUM_WORLDS, device="cpu")


def start_frames(env: ManagerBasedRLEnv) -> list[int]:
    """One frame per world: in contact with the object where the clip labels contact (a
    second into the first labelled contact, then 0.4 s apart), spread over the clip else."""
    cmd = env.command_manager.get_term("motion")
    labels = getattr(cmd, "orig_labels", None)
    if labels is None:
        return [50 + 100 * w for w in range(NUM_WORLDS)]
    touching = (labels > 0).flatten(1).any(1).nonzero()
    assert len(touching) > 0, "the clip labels no contact"
    first = int(touching[0]) + 50
    return [min(first + 20 * w, cmd.num_frames - 2) for w in range(NUM_WORLDS)]


def place(env: ManagerBasedRLEnv, frames: list[int]) -> None:
    """Each world exactly on the reference at its frame (no reset noise)."""
    cmd = env.command_manager.get_term("motion")
    for w, frame in enumerate(frames):
        mask = torch.zeros(NUM_WORLDS, dtype=torch.bool)
        mask[w] = True
        if hasattr(cmd, "start_episode"):
            cmd.start_episode(mask, frame)
        else:
            cmd.start_at(mask, frame)
    env.refresh_after_state_write(torch.ones(NUM_WORLDS, dtype=torch.bool))


def copy_world_state(src: ManagerBasedRLEnv, dst: ManagerBasedRLEnv) -> None:
    """``dst`` gets ``src``'s state and per-world model fields (the same start)."""
    for name in ("qpos", "qvel", "ctrl", "mocap_pos", "mocap_quat", "qacc_warmstart"):
        getattr(dst.sim, name).copy_(getattr(src.sim, name))
    for name in src.sim.per_world_fields:
        dst.sim.model_field(name).copy_(src.sim.model_field(name))
    dst.refresh_after_state_write(torch.ones(NUM_WORLDS, dtype=torch.bool))


def pair_forces(env: ManagerBasedRLEnv) -> dict[tuple[int, int, int], torch.Tensor]:
    """Net world-frame force on geom[1] from geom[0] per (world, geom pair) in contact."""
    sim = env.sim
    n = int(sim.nacon[0])
    out: dict[tuple[int, int, int], torch.Tensor] = {}
    keys = zip(sim.contact_worldid[:n].tolist(), sim.contact_geom[:n].tolist(), strict=True)
    for (w, (g0, g1)), f in zip(keys, sim.contact_force_w[:n, :3], strict=True):
        key = (w, g0, g1)
        out[key] = out.get(key, torch.zeros(3)) + f
    return out


@pytest.fixture(scope="module", params=TASKS)
def engines(request: pytest.FixtureRequest) -> Iterator[dict[str, ManagerBasedRLEnv]]:
    torch.manual_seed(0)
    envs = {name: build(request.param, name) for name in ("mujoco-warp", "mujoco")}
    warp_env, host_env = envs["mujoco-warp"], envs["mujoco"]
    place(warp_env, start_frames(warp_env))
    copy_world_state(warp_env, host_env)
    yield envs
    for env in envs.values():
        env.close()


def test_the_engines_agree_over_a_short_horizon(
    engines: dict[str, ManagerBasedRLEnv],
) -> None:
    warp_env, host_env = engines["mujoco-warp"], engines["mujoco"]
    torch.testing.assert_close(host_env.sim.xpos, warp_env.sim.xpos, atol=1e-4, rtol=0.0)
    cmd = warp_env.command_manager.get_term("motion")
    targets = cmd.joint_pos.clone()  # servos toward each world's reference pose
    for _ in range(STEPS):
        for env in engines.values():
            env.robot.set_joint_targets(targets)
            env.sim.step()
    for view in ("joint_pos", "root_pos_w", "root_quat_w"):
        torch.testing.assert_close(getattr(host_env.robot, view), getattr(warp_env.robot, view),
                                   atol=ROBOT_ATOL, rtol=0.0, msg=view)
    for name in host_env.scene.objects:
        host_obj, warp_obj = host_env.scene[name], warp_env.scene[name]
        torch.testing.assert_close(host_obj.pos_w, warp_obj.pos_w, atol=OBJECT_ATOL, rtol=0.0,
                                   msg=name)
    f_warp, f_host = pair_forces(warp_env), pair_forces(host_env)
    worlds_in_contact = {w for w, _, _ in f_warp}
    assert worlds_in_contact == set(range(NUM_WORLDS)), "a world without contacts tests little"
    for name, mine, other in (("mujoco", f_host, f_warp), ("mujoco-warp", f_warp, f_host)):
        strong = {k for k, f in mine.items() if float(f.norm()) > PAIR_MIN_FORCE}
        assert strong <= other.keys(), f"pairs only {name} has in contact: {strong - other.keys()}"
    for key in f_warp.keys() & f_host.keys():
        torch.testing.assert_close(f_host[key], f_warp[key], atol=FORCE_ATOL, rtol=FORCE_RTOL,
                                   msg=f"(world, geom, geom) {key}")
    total = sum(float(f.norm()) for f in f_warp.values())
    assert total > 100.0, f"the worlds barely touch anything ({total:.0f} N)"
    if warp_env.scene.objects:  # the robot or the floor touches the object somewhere
        robot_and_floor = set(torch.nonzero(object_geom_mask(warp_env) == 0).flatten().tolist())
        on_object = [k for k, f in f_warp.items() if float(f.norm()) > PAIR_MIN_FORCE
                     and not {k[1], k[2]} <= robot_and_floor]
        assert on_object, "no contact with the object to compare"


def object_geom_mask(env: ManagerBasedRLEnv) -> torch.Tensor:
    """(ngeom,) 1 for the geoms of the scene's objects (neither the robot's nor the
    world body's)."""
    m = env.mj_model
    robot_root = int(m.body_rootid[env.robot.root_body_id])
    root = torch.as_tensor(m.body_rootid[m.geom_bodyid])
    return ((root != robot_root) & (torch.as_tensor(m.geom_bodyid) != 0)).int()
