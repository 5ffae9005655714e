"""MuJoCo's C library as the physics (``SimCfg.physics = "mujoco"``, the CPU default): one
world against mujoco-warp from the same seated state (the same motion, the same contact
forces on the chair, sign and world frame included), worlds stepped independently with
their own randomised model fields, and the clear errors for what it cannot do. Several
worlds against mujoco-warp in three scenes: ``test_mujoco_parity.py``."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import torch
import warp as wp

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.registry import get_task
from contactmimic.sim.mujoco_physics import KINEMATICS
from contactmimic.sim.physics_choice import check_physics

TASK = "Sit-And-Squat"


def seated_env(physics: str) -> ManagerBasedRLEnv:
    cfg = get_task(TASK).env_cfg()
    cfg.sim.physics = physics
    for group in cfg.observations.values():
        group.enable_corruption = False
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    return ManagerBasedRLEnv(cfg, num_envs=1, device="cpu")


def seat(env: ManagerBasedRLEnv) -> None:
    """Exactly on the reference, a second into the pelvis's first labelled contact."""
    cmd = env.command_manager.get_term("motion")
    pelvis = cmd.body_names.index("pelvis")
    labelled = (cmd.orig_labels[:, pelvis] > 0).any(-1).nonzero()
    assert len(labelled) > 0, "the clip never seats the pelvis"
    frame = int(labelled[0]) + 50
    everyone = torch.ones(1, dtype=torch.bool)
    cmd.start_episode(everyone, frame)
    env.sim.qpos[0, 2] -= 0.01  # onto the seat (labels start within 1 cm of it)
    env.refresh_after_state_write(everyone)
    env.action_manager.reset(everyone)


def hold_pose(env: ManagerBasedRLEnv) -> torch.Tensor:
    """The actions whose servo targets are the reference's joint positions."""
    (term,) = env.action_manager.terms.values()
    ref = env.command_manager.get_term("motion").joint_pos
    return (ref - term.offset) / term.scale


@pytest.fixture(scope="module")
def engines() -> Iterator[dict[str, ManagerBasedRLEnv]]:
    envs = {name: seated_env(name) for name in ("mujoco-warp", "mujoco")}
    yield envs
    for env in envs.values():
        env.close()


def pelvis_force(env: ManagerBasedRLEnv) -> torch.Tensor:
    """(parts,) net force of the pelvis on the chair's parts (N)."""
    chair = env.scene["chair"]
    return chair.force()[0, chair.contact_bodies.index("pelvis")]


def pair_forces(env: ManagerBasedRLEnv) -> dict[tuple[int, int], torch.Tensor]:
    """Net world-frame force on geom[1] from geom[0], summed per geom pair in contact."""
    sim = env.sim
    n = int(sim.nacon[0])
    out: dict[tuple[int, int], torch.Tensor] = {}
    for (g0, g1), f in zip(sim.contact_geom[:n].tolist(), sim.contact_force_w[:n, :3],
                           strict=True):
        out[(g0, g1)] = out.get((g0, g1), torch.zeros(3)) + f
    return out


def test_the_same_step_as_mujoco_warp_from_a_seated_state(
    engines: dict[str, ManagerBasedRLEnv],
) -> None:
    warp_env, host_env = engines["mujoco-warp"], engines["mujoco"]
    for env in engines.values():
        seat(env)
    torch.testing.assert_close(host_env.sim.qpos, warp_env.sim.qpos)
    for _ in range(5):  # 0.1 s: the servos hold the seated pose, the robot settles on the seat
        for env in engines.values():
            env.step(hold_pose(env))
    torch.testing.assert_close(host_env.sim.qpos, warp_env.sim.qpos, atol=5e-3, rtol=0.0)
    torch.testing.assert_close(host_env.sim.xpos, warp_env.sim.xpos, atol=5e-3, rtol=0.0)

    # The seated pelvis pushes down on the seat: same magnitude and direction on both.
    f_warp, f_host = pelvis_force(warp_env), pelvis_force(host_env)
    assert f_warp.sum() > 50.0, f"the pelvis barely touches the seat ({f_warp.sum():.1f} N)"
    torch.testing.assert_close(f_host, f_warp, atol=10.0, rtol=0.15)
    # Every geom pair in contact (feet on the floor, pelvis on the seat): the same net
    # world-frame force vector, on the same side of the pair.
    f_host, f_warp = pair_forces(host_env), pair_forces(warp_env)
    assert f_host.keys() == f_warp.keys()
    for pair, f in f_warp.items():
        torch.testing.assert_close(f_host[pair], f, atol=10.0, rtol=0.15, msg=str(pair))


def test_state_written_by_a_reset_reaches_the_host_physics(
    engines: dict[str, ManagerBasedRLEnv],
) -> None:
    env = engines["mujoco"]
    seat(env)
    env.sim.step()  # the write happened in the mujoco-warp buffers only
    torch.testing.assert_close(
        torch.from_numpy(env.sim.host_physics.datas[0].qpos).float(), env.sim.qpos[0])
    seat(env)
    before = env.sim.qpos.clone()
    env.sim.qpos[0, 2] += 0.3  # lift the robot by hand: it must fall from there
    env.sim.step()
    assert env.sim.qpos[0, 2] > before[0, 2] + 0.25


def test_its_kinematics_pass_is_mujoco_warps(engines: dict[str, ManagerBasedRLEnv]) -> None:
    """The host writes the kinematics of the new state itself: every quantity mujoco-warp's
    pass computes must come out the same."""
    env = engines["mujoco"]
    seat(env)
    env.sim.qvel[0, :6] = torch.tensor([0.3, -0.2, 0.1, 0.5, -0.4, 0.2])  # cvel is not 0
    env.sim.step()
    data = env.sim.wp_data
    host = {name: wp.to_torch(getattr(data, name)).clone() for name in KINEMATICS}
    env.sim.forward_kinematics()  # mujoco-warp's own pass of the same qpos/qvel
    for name in KINEMATICS:
        torch.testing.assert_close(host[name], wp.to_torch(getattr(data, name)), atol=1e-4,
                                   rtol=1e-4, msg=name)
    assert host["cvel"].abs().max() > 0.1


def test_what_it_cannot_do_is_one_clear_error() -> None:
    with pytest.raises(ContactMimicError, match=r"runs on the CPU.*choose from mujoco"):
        check_physics("mujoco", "cuda:0")
    assert check_physics(None, "cuda:0") == "mujoco-warp"
    assert check_physics(None, "cpu") == "mujoco"
    cfg = get_task("Track-Stand-Squat").env_cfg()
    cfg.sim.physics = "bullet"
    with pytest.raises(ContactMimicError, match="unknown physics 'bullet'; choose from mujoco, "
                       "mujoco-warp"):
        ManagerBasedRLEnv(cfg, num_envs=1, device="cpu")


def tracking_env(num_envs: int, physics: str = "mujoco") -> ManagerBasedRLEnv:
    cfg = get_task("Track-Stand-Squat").env_cfg()
    cfg.sim.physics = physics
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    return ManagerBasedRLEnv(cfg, num_envs=num_envs, device="cpu")


def test_worlds_step_independently_with_their_own_model_fields() -> None:
    """Three worlds from one state: worlds 0 and 2 share their model fields and stay
    bit-identical to a one-world env of the same fields; world 1, whose torso's centre of
    mass sits 8 cm forward and whose feet slip, moves otherwise, and its MjModel carries its
    own values."""
    torch.manual_seed(0)
    env, alone = tracking_env(3), tracking_env(1)
    sim = env.sim
    assert sim.host_physics is not None and sim.physics == "mujoco"
    # the startup events randomised the frictions per world: each world's MjModel has its own
    sim.step()
    friction = sim.model_field("geom_friction")
    assert not torch.equal(friction[0], friction[1])
    for w in range(3):
        model = sim.host_physics.models[w]
        np.testing.assert_array_equal(model.geom_friction, friction[w].numpy())
    # one state and one set of fields for all, then world 1 changed
    for name in ("qpos", "qvel", "ctrl"):
        getattr(sim, name)[:] = getattr(sim, name)[0]
    for name in sim.per_world_fields:
        field = sim.model_field(name)
        field[:] = field[0]
        alone.sim.model_field(name)[0] = field[0]
    torso = env.robot.body_ids(["torso_link"])[0]
    sim.model_field("body_ipos")[1, torso, 0] += 0.08  # its centre of mass 8 cm forward
    sim.model_field("geom_friction")[1] *= 0.2
    for name in ("qpos", "qvel", "ctrl"):
        getattr(alone.sim, name)[0] = getattr(sim, name)[0]
    everyone = torch.ones(3, dtype=torch.bool)
    env.refresh_after_state_write(everyone)
    alone.refresh_after_state_write(torch.ones(1, dtype=torch.bool))
    for _ in range(10):
        sim.step()
        alone.sim.step()
    assert torch.equal(sim.qpos[0], alone.sim.qpos[0])
    assert torch.equal(sim.qpos[2], sim.qpos[0])
    assert torch.equal(sim.xpos[2], sim.xpos[0])
    assert (sim.qpos[1] - sim.qpos[0]).abs().max() > 1e-4
    for name in ("geom_friction", "body_ipos"):
        np.testing.assert_allclose(getattr(sim.host_physics.models[1], name),
                                   sim.model_field(name)[1].numpy(), err_msg=name)
    env.close()
    alone.close()
