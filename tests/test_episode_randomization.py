"""Domain randomisation at each episode start (paper, appendix): a world's link masses,
joint friction and object friction are drawn again at each of its resets, inside their
ranges, and the other worlds keep theirs; the run record names the terms and ranges."""

from __future__ import annotations

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task


@pytest.fixture(scope="module")
def sit_env() -> ManagerBasedRLEnv:
    torch.manual_seed(0)
    cfg = get_task("Sit-And-Squat").env_cfg()
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    return ManagerBasedRLEnv(cfg, num_envs=4, device="cpu")


def _robot_links(env: ManagerBasedRLEnv) -> list[int]:
    m = env.mj_model
    return [b for b in range(m.nbody) if m.body_rootid[b] == env.robot.root_body_id]


def test_masses_and_frictions_change_at_each_reset_inside_their_ranges(
        sit_env: ManagerBasedRLEnv) -> None:
    env = sit_env
    modes = {k: v.mode for k, v in env.cfg.events.items()}
    for name in ("link_masses", "joint_friction", "object_friction"):
        assert modes[name] == "reset", modes
    links = _robot_links(env)
    base = torch.as_tensor(env.mj_model.body_mass[links], dtype=torch.float32)
    mass = env.sim.model_field("body_mass")
    friction = env.sim.model_field("dof_frictionloss")
    dofs = env.robot.joint_dof_idx
    world0 = torch.tensor([True, False, False, False])
    seen = []
    for _ in range(3):
        before_other = mass[1:, links].clone()
        env.reset_worlds(world0, log=False)
        ratio = mass[0, links] / base
        assert float(ratio.min()) >= 0.9 - 1e-6 and float(ratio.max()) <= 1.1 + 1e-6
        f = friction[0, dofs]
        assert float(f.min()) >= 0.0 and float(f.max()) <= 0.3 + 1e-6
        assert torch.equal(mass[1:, links], before_other)  # the other worlds keep theirs
        seen.append(mass[0, links].clone())
    assert not torch.equal(seen[0], seen[1]) and not torch.equal(seen[1], seen[2])
    record = env.event_manager.run_record()["randomization"]
    assert record["terms"]["link_masses"] == {"mode": "reset", "fields": ["body_mass"],
                                              "scale_range": [0.9, 1.1]}
    assert record["draws_per_world"]["max"] >= 4  # the build's reset and three more


def test_the_physics_steps_with_the_new_draw(sit_env: ManagerBasedRLEnv) -> None:
    """MuJoCo's C physics steps each world with its own model: after a reset, world 0's
    model carries the drawn masses (the CPU engine syncs changed fields into it)."""
    env = sit_env
    world0 = torch.tensor([True, False, False, False])
    env.reset_worlds(world0, log=False)
    env.step(torch.zeros(env.num_envs, env.num_actions))
    physics = env.sim.host_physics
    assert physics is not None  # the CPU default
    models = physics.models
    links = _robot_links(env)
    drawn = env.sim.model_field("body_mass")[0, links].double().numpy()
    assert drawn == pytest.approx(models[0].body_mass[links], rel=1e-6)
