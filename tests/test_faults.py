"""Faults a long run must survive: a world whose physics blows up (NaN, exploding
velocity) is caught on the device, terminated and reset, and nothing non-finite reaches the
runner. Uses the session-wide ``tracking_env`` (4 worlds, CPU)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.sim.contact_reduction import attach_reducer
from contactmimic.sim.contact_sensors import ContactPair, ContactSensorCfg, contact_sensor_slots
from contactmimic.sim.simulator import SimCfg, Simulator

FAULT_STEP = 2  # the fault is written after this many steps of the rollout
STEPS = 4
WORLD = 1
ROOT_VX = 0  # qvel index of the root's x velocity


@dataclass
class Step:
    qpos: torch.Tensor
    qvel: torch.Tensor
    obs: dict[str, torch.Tensor]
    rewards: torch.Tensor
    dones: torch.Tensor
    diverged: torch.Tensor
    episode_length: torch.Tensor
    contact_forces: torch.Tensor


def rollout(env: ManagerBasedRLEnv, fault: Callable[[ManagerBasedRLEnv], None] | None
            ) -> list[Step]:
    """STEPS zero-action steps from a seeded reset; ``fault`` edits the state before step
    FAULT_STEP (as a blow-up inside the physics would leave it)."""
    torch.manual_seed(123)
    env.reset()
    actions = torch.zeros(env.num_envs, env.num_actions)
    out = []
    for k in range(STEPS):
        if fault is not None and k == FAULT_STEP:
            fault(env)
        obs, rewards, dones, _ = env.step(actions)
        out.append(Step(env.sim.qpos.clone(), env.sim.qvel.clone(),
                        {g: v.clone() for g, v in obs.items()}, rewards, dones,
                        env.sim.diverged.clone(), env.episode_length_buf.clone(),
                        env.contact_forces.latest_net_force.clone()))
    return out


def nan_velocity(env: ManagerBasedRLEnv) -> None:
    env.sim.qvel[WORLD, 6 + 3] = float("nan")  # one joint of world WORLD


def huge_velocity(env: ManagerBasedRLEnv) -> None:
    env.sim.qvel[WORLD, ROOT_VX] = 1e6  # the root flies off at 1000 km/s


ENGINES = ("mujoco-warp", "mujoco")
"""The guard runs after either engine's substeps: a world blown up in mujoco-warp is NaN or
huge; one MuJoCo finds unstable comes back NaN (``sim/mujoco_physics.py``)."""


def resting_box_forces(fault: float | None, physics: str) -> tuple[Simulator, torch.Tensor]:
    """Two worlds of a box resting on the floor, one control step; ``fault`` is written
    into world 1's vertical velocity first. Returns the box/floor force per world."""
    import mujoco
    from test_sim import HALF, boxes_xml

    mjm = mujoco.MjModel.from_xml_string(boxes_xml([(0.0, 0.0, HALF)]))
    sim = Simulator(mjm, num_worlds=2, device="cpu", cfg=SimCfg(decimation=4, physics=physics))
    sensor = ContactSensorCfg((ContactPair(name="box/floor", body="box0", other="floor"),))
    reducer = attach_reducer(sim, contact_sensor_slots(mjm, "box", sensor))
    sim.step()
    if fault is not None:
        sim.qvel[1, 2] = fault
    sim.step()
    return sim, reducer.latest_net_force[:, 0].clone()


@pytest.mark.parametrize("physics", ENGINES)
@pytest.mark.parametrize("fault", [float("nan"), -1e6], ids=["nan", "huge"])
def test_guard_zeroes_the_contact_forces_of_a_diverged_world(fault: float, physics: str
                                                             ) -> None:
    clean_sim, clean = resting_box_forces(None, physics)
    sim, forces = resting_box_forces(fault, physics)
    assert sim.diverged.tolist() == [False, True]
    assert torch.all(forces[1] == 0.0), forces  # not the forces of the blown-up state
    assert torch.equal(forces[0], clean[0]) and clean[0].norm() > 1.0  # the box's weight
    assert torch.equal(sim.qpos[0], clean_sim.qpos[0])
    assert torch.equal(sim.qpos[1], torch.as_tensor(sim.mj_data.qpos, dtype=torch.float32))
    assert torch.all(sim.qvel[1] == 0.0)


@pytest.fixture(scope="module", params=ENGINES)
def engine_env(request: pytest.FixtureRequest) -> ManagerBasedRLEnv:
    """The session's tracking env on each engine."""
    name = "warp_tracking_env" if request.param == "mujoco-warp" else "tracking_env"
    env: ManagerBasedRLEnv = request.getfixturevalue(name)
    assert env.sim.physics == request.param
    return env


@pytest.fixture(scope="module")
def clean_rollout(engine_env: ManagerBasedRLEnv) -> list[Step]:
    return rollout(engine_env, None)


@pytest.mark.parametrize("fault", [nan_velocity, huge_velocity], ids=["nan", "huge"])
def test_diverged_world_resets_and_others_are_untouched(
    engine_env: ManagerBasedRLEnv, clean_rollout: list[Step],
    fault: Callable[[ManagerBasedRLEnv], None],
) -> None:
    env = engine_env
    faulty = rollout(env, fault)
    others = torch.arange(env.num_envs) != WORLD
    hit = faulty[FAULT_STEP]
    expected = ~others
    assert torch.equal(hit.diverged, expected), hit.diverged
    assert hit.dones[WORLD] and hit.episode_length[WORLD] == 0  # terminated and reset
    assert hit.rewards[WORLD] == 0.0
    for k, (clean, step) in enumerate(zip(clean_rollout, faulty, strict=True)):
        assert torch.isfinite(step.qpos).all() and torch.isfinite(step.qvel).all(), k
        assert torch.isfinite(step.rewards).all(), k
        assert torch.isfinite(step.contact_forces).all(), k
        assert torch.equal(step.contact_forces[others], clean.contact_forces[others]), k
        for group, value in step.obs.items():
            assert torch.isfinite(value).all(), (k, group)
        # bit-identical elsewhere: the guard writes only the world that blew up
        assert torch.equal(step.qpos[others], clean.qpos[others]), k
        assert torch.equal(step.qvel[others], clean.qvel[others]), k
        assert torch.equal(step.rewards[others], clean.rewards[others]), k
        for group, value in step.obs.items():
            assert torch.equal(value[others], clean.obs[group][others]), (k, group)
        if k < FAULT_STEP:
            assert torch.equal(step.qpos, clean.qpos), k
    after = faulty[FAULT_STEP + 1]  # restarted from its new start frame, not diverging
    assert not after.diverged.any() and after.episode_length[WORLD] == 1
    env.reset()


def test_divergence_is_counted_in_the_rollout_log_with_a_warning(
    tracking_env: ManagerBasedRLEnv, capsys: pytest.CaptureFixture[str]
) -> None:
    env = tracking_env
    env.reset()
    env._steps_in_log_window = env.cfg.log_interval_steps - 1  # the next step ends a window
    huge_velocity(env)
    _, _, _, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    log = extras["log"]
    assert log["Faults/diverged"] >= 1.0
    assert log["Episode_Termination/diverged"] > 0.0
    assert all(torch.isfinite(v) for v in log.values())
    warning = [ln for ln in capsys.readouterr().err.splitlines() if "diverged" in ln]
    assert len(warning) == 1 and warning[0].startswith("warning: ")
    assert "SimCfg.divergence.warn_rate" in warning[0]
    env.reset()


def test_training_with_faults_every_few_steps_stays_finite(
    tracking_env: ManagerBasedRLEnv,
) -> None:
    """Two PPO iterations while a world blows up every third step (NaN and huge velocity in
    turn): rsl-rl's own NaN check passes every step and the networks end finite."""
    from contactmimic.registry import get_task
    from contactmimic.rl.runner import ContactMimicRunner

    env = tracking_env
    cfg = get_task("Track-Stand-Squat").runner_cfg().to_rsl_rl()
    cfg["num_steps_per_env"] = 4
    cfg["check_for_nan"] = True
    runner = ContactMimicRunner(env, cfg, log_dir=None, device="cpu")
    step, faults = env.step, []

    def faulty_step(actions: torch.Tensor):  # type: ignore[no-untyped-def]
        if len(faults) % 3 == 2:
            (nan_velocity if len(faults) % 2 else huge_velocity)(env)
        faults.append(len(faults))
        return step(actions)

    env.step = faulty_step  # type: ignore[method-assign]
    try:
        runner.learn(num_learning_iterations=2)
    finally:
        del env.step  # back to the class's step
        env.reset()
    assert len(faults) == 8
    state = [v for m in (runner.alg.actor, runner.alg.critic) for v in m.state_dict().values()
             if v.is_floating_point()]  # weights and the observation normalisers
    assert state and all(torch.isfinite(v).all() for v in state)
