"""The Track-Stand-Squat manager-based env on mujoco-warp (CPU), through the session-wide
``tracking_env`` fixture. Every test resets what it relies on and puts back what it
changed by hand, so the order of the tests does not matter."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.robots.g1 import constants as g1
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand

ACTOR_DIM = 160  # command 58 + anchor pos 3 + anchor ori 6 + lin 3 + ang 3 + 29 + 29 + 29
CRITIC_DIM = 286  # actor terms without noise + 14 body positions (3) + orientations (6)


def motion(env: ManagerBasedRLEnv) -> MotionCommand:
    cmd = env.command_manager.get_term("motion")
    assert isinstance(cmd, MotionCommand)
    return cmd


def zeros(env: ManagerBasedRLEnv) -> torch.Tensor:
    return torch.zeros(env.num_envs, env.num_actions)


def body_errors(cmd: MotionCommand) -> torch.Tensor:
    """(N, bodies) distance of each tracked robot body from its robot-relative reference."""
    return (cmd.body_pos_relative_w - cmd.robot_body_pos_w).norm(dim=-1)


@contextmanager
def reset_noise(cmd: MotionCommand, **changes: object) -> Iterator[None]:
    saved = {k: getattr(cmd, k) for k in changes}
    for k, v in changes.items():
        setattr(cmd, k, v)
    try:
        yield
    finally:
        for k, v in saved.items():
            setattr(cmd, k, v)


def test_observation_groups(tracking_env: ManagerBasedRLEnv) -> None:
    env = tracking_env
    obs = env.reset()
    assert set(obs.keys()) == {"actor", "critic"}
    assert obs["actor"].shape == (env.num_envs, ACTOR_DIM)
    assert obs["critic"].shape == (env.num_envs, CRITIC_DIM)
    assert torch.isfinite(obs["actor"]).all() and torch.isfinite(obs["critic"]).all()
    layout = env.observation_manager.describe()
    assert sum(w for _, w in layout["actor"]) == ACTOR_DIM
    assert sum(w for _, w in layout["critic"]) == CRITIC_DIM
    assert [n for n, _ in layout["actor"]][:2] == ["command", "motion_anchor_pos_b"]
    assert env.get_observations() is env.obs_buf


def test_step_outputs_and_log_cadence(tracking_env: ManagerBasedRLEnv) -> None:
    env = tracking_env
    env.reset()
    n = env.num_envs
    _, rewards, dones, extras = env.step(zeros(env))
    assert rewards.shape == (n,) and torch.isfinite(rewards).all()
    # reference-state init: the tracking terms pay from the first step
    assert torch.all(rewards > 0.0), rewards
    assert dones.shape == (n,) and dones.dtype == torch.bool
    assert extras["time_outs"].shape == (n,) and extras["time_outs"].dtype == torch.bool

    interval = env.cfg.log_interval_steps
    assert interval == 24
    steps = 1
    while "log" not in extras:  # the window started before this test
        assert steps < interval
        _, rewards, _, extras = env.step(zeros(env))
        steps += 1
        assert torch.isfinite(rewards).all()
    for k in range(1, interval + 1):
        _, rewards, _, extras = env.step(zeros(env))
        assert torch.isfinite(rewards).all()
        assert ("log" in extras) == (k == interval), k
    log = extras["log"]
    for name in env.reward_manager.names:
        assert f"Episode_Reward/{name}" in log
    for key in ("Episode_Termination/anchor_pos", "Episode/length_s"):
        assert key in log
    assert any(k.startswith("Metrics/motion/") for k in log)
    assert all(v.ndim == 0 and torch.isfinite(v) for v in log.values())


def test_reference_state_init(tracking_env: ManagerBasedRLEnv) -> None:
    env = tracking_env
    cmd = motion(env)
    env.reset()
    ts = cmd.time_steps
    assert torch.all((ts >= 0) & (ts <= cmd.num_frames - 2)), ts
    err = body_errors(cmd)  # pose noise (5 cm, 0.1 rad) and joint noise (0.1 rad)
    assert torch.all(err.mean(-1) < 0.06), err
    assert torch.all(err.max(-1).values < 0.2), err
    dz = (cmd.anchor_pos_w[:, 2] - cmd.robot_anchor_pos_w[:, 2]).abs()
    assert torch.all(dz < 0.03), dz
    root_off = env.robot.root_pos_w - cmd.ref_root_pos[ts]
    assert torch.all(root_off.abs() <= torch.tensor([0.05, 0.05, 0.01]) + 1e-5), root_off
    assert torch.all((env.robot.joint_pos - cmd.ref_joint_pos[ts]).abs() <= 0.1 + 1e-5)
    assert torch.allclose(env.robot.joint_vel, cmd.ref_joint_vel[ts])
    assert torch.all(env.episode_length_buf == 0)

    # without the noise the robot is put exactly on the reference frame
    with reset_noise(cmd, pose_range={}, velocity_range={}, joint_position_range=(0.0, 0.0)):
        env.reset()
        ts = cmd.time_steps
        assert torch.all(body_errors(cmd) < 2e-3), body_errors(cmd)
        assert torch.allclose(env.robot.root_pos_w, cmd.ref_root_pos[ts], atol=1e-5)
        assert torch.allclose(cmd.robot_anchor_pos_w, cmd.anchor_pos_w, atol=2e-3)
    env.reset()


def test_anchor_height_termination_and_auto_reset(tracking_env: ManagerBasedRLEnv) -> None:
    env = tracking_env
    cmd = motion(env)
    tm = env.termination_manager
    env.reset()
    world = 1
    a = env.robot.root_qpos_adr
    env.sim.qpos[world, a + 2] = 0.2  # pelvis 0.2 m above the floor: torso far too low
    env.sim.forward_kinematics()
    _, rewards, dones, extras = env.step(zeros(env))
    assert torch.isfinite(rewards).all()
    anchor = [t.name for t in tm.terms].index("anchor_pos")
    fired = tm.term_dones[anchor]
    expected = torch.zeros(env.num_envs, dtype=torch.bool)
    expected[world] = True
    assert torch.equal(fired, expected), fired
    assert dones[world] and tm.terminated[world] and not extras["time_outs"][world]
    # auto-reset of that world only
    assert env.episode_length_buf[world] == 0
    others = torch.arange(env.num_envs) != world
    assert torch.all(env.episode_length_buf[others & ~dones] == 1)
    assert env.robot.root_pos_w[world, 2] > 0.5
    assert body_errors(cmd)[world].mean() < 0.06
    assert torch.isfinite(env.obs_buf["actor"]).all()
    env.reset()


def test_time_out_is_not_a_termination(tracking_env: ManagerBasedRLEnv) -> None:
    env = tracking_env
    tm = env.termination_manager
    env.reset()
    env.episode_length_buf[0] = env.max_episode_length - 1
    _, _, dones, extras = env.step(zeros(env))
    assert dones[0] and extras["time_outs"][0] and not tm.terminated[0]
    assert env.episode_length_buf[0] == 0
    env.reset()


def test_action_term_maps_unit_action(tracking_env: ManagerBasedRLEnv) -> None:
    env = tracking_env
    am = env.action_manager
    scale = torch.tensor(g1.ACTION_SCALE)
    nominal = torch.tensor(g1.DEFAULT_JOINT_POS)
    # start-up randomised the default pose (calibration offset) per world, within 0.01 rad
    assert torch.all((env.default_joint_pos - nominal).abs() <= 0.01 + 1e-6)
    assert not torch.allclose(env.default_joint_pos[0], env.default_joint_pos[1])
    ctrl = env.sim.ctrl[:, env.robot.actuator_idx]
    try:
        am.process(torch.ones(env.num_envs, env.num_actions))
        am.apply()
        ctrl = env.sim.ctrl[:, env.robot.actuator_idx]
        assert torch.allclose(ctrl, env.default_joint_pos + scale, atol=1e-6)
        am.process(zeros(env))
        am.apply()
        ctrl = env.sim.ctrl[:, env.robot.actuator_idx]
        assert torch.allclose(ctrl, env.default_joint_pos, atol=1e-6)
        with pytest.raises(ContactMimicError, match="expects 29"):
            am.process(torch.zeros(env.num_envs, 3))
    finally:
        env.reset()


def test_adaptive_sampling_favours_failed_bin(tracking_env: ManagerBasedRLEnv) -> None:
    env = tracking_env
    cmd = motion(env)
    tm = env.termination_manager
    everyone = torch.ones(env.num_envs, dtype=torch.bool)
    saved = cmd.bin_failed_count.clone()
    frames_per_bin = (cmd.num_frames - 1) / cmd.num_bins
    assert cmd.num_bins == 8
    try:
        # every world fails in bin 5
        cmd.bin_failed_count.zero_()
        cmd.time_steps[:] = int(5.5 * frames_per_bin)
        tm.terminated[:] = True
        cmd._resample(everyone)
        alpha = cmd.adaptive_alpha
        expected = torch.zeros(cmd.num_bins)
        expected[5] = alpha * env.num_envs
        assert torch.allclose(cmd.bin_failed_count, expected)
        probs = cmd._sampling_probabilities()
        assert probs.argmax() == 5
        assert torch.all(probs[5] > probs[torch.arange(cmd.num_bins) != 5])
        assert probs.sum().item() == pytest.approx(1.0)

        # a bin with many failures draws most start frames
        tm.terminated[:] = False
        cmd.bin_failed_count.zero_()
        cmd.bin_failed_count[2] = 1.0
        torch.manual_seed(0)
        starts = []
        for _ in range(10):
            cmd._resample(everyone)
            starts.append(cmd.time_steps.clone())
        bins = (torch.cat(starts).float() / frames_per_bin).long()
        assert (bins == 2).float().mean() > 0.6, bins
    finally:
        tm.terminated[:] = False
        cmd.bin_failed_count = saved
        env.reset()


def test_adaptive_kernel_spreads_failures_to_earlier_bins(
    tracking_env: ManagerBasedRLEnv,
) -> None:
    cmd = motion(tracking_env)
    saved_kernel, saved_count = cmd.kernel, cmd.bin_failed_count.clone()
    lam = 0.8
    k = torch.tensor([1.0, lam, lam * lam])
    try:
        cmd.kernel = k / k.sum()
        cmd.bin_failed_count.zero_()
        cmd.bin_failed_count[5] = 1.0
        p = cmd._sampling_probabilities()
        # the failing bin most, the bins before it less and less, the others at the floor
        assert p[5] > p[4] > p[3] > p[2], p
        assert torch.allclose(p[[0, 1, 2, 6, 7]], p[0].expand(5))
    finally:
        cmd.kernel, cmd.bin_failed_count = saved_kernel, saved_count


def _tensors(obj: object, prefix: str, seen: set[int], out: dict[str, torch.Tensor]) -> None:
    """Every tensor reachable from ``obj``'s attributes (managers, terms, commands)."""
    if id(obj) in seen or isinstance(obj, (int, float, str, bool, type)) or obj is None:
        return
    seen.add(id(obj))
    if isinstance(obj, torch.Tensor):
        out[prefix] = obj
        return
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple)):
        items = enumerate(obj)
    elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("contactmimic"):
        items = vars(obj).items()
    else:
        return
    for k, v in items:
        _tensors(v, f"{prefix}.{k}", seen, out)


@pytest.mark.parametrize("physics", ["mujoco-warp", "mujoco"])
def test_step_writes_only_into_persistent_buffers(
    physics: str, request: pytest.FixtureRequest
) -> None:
    """What a CUDA graph of the step needs, checked on the code it replays (mujoco-warp's
    physics; MuJoCo's keeps it too): every tensor the env and its managers hold keeps its
    storage across steps and resets (values are updated in place, nothing is rebound), and
    the step's outputs come from those buffers."""
    env = request.getfixturevalue(
        "warp_tracking_env" if physics == "mujoco-warp" else "tracking_env")
    assert env.sim.physics == physics
    env.reset()
    env.step(torch.zeros(env.num_envs, env.num_actions))  # the eager steps before a capture
    before: dict[str, torch.Tensor] = {}
    _tensors(env, "env", set(), before)
    before.pop("env.obs_buf", None)
    ptrs = {k: v.data_ptr() for k, v in before.items()}
    for _ in range(4):
        env._step_core()  # the graph's body
    env.reset()
    after: dict[str, torch.Tensor] = {}
    _tensors(env, "env", set(), after)
    rebound = [k for k, p in ptrs.items() if k in after and after[k].data_ptr() != p]
    assert not rebound, rebound
    assert len(ptrs) > 50  # the walk reached the managers' buffers
    obs_ptrs = {k: v.data_ptr() for k, v in env.obs_buf.items()}
    env._step_core()
    assert {k: v.data_ptr() for k, v in env.obs_buf.items()} == obs_ptrs


def test_public_reset_worlds_and_refresh_observations(tracking_env: ManagerBasedRLEnv) -> None:
    """What evaluation, the viewer and tools use between steps: reset some worlds, then
    recompute the observations the next action sees."""
    env = tracking_env
    env.reset()
    for _ in range(3):
        env.step(zeros(env))
    world = 2
    mask = torch.zeros(env.num_envs, dtype=torch.bool)
    mask[world] = True
    before = env.get_observations()["actor"].clone()
    lengths = env.episode_length_buf.clone()
    env.reset_worlds(mask, log=False)
    assert env.episode_length_buf[world] == 0
    assert torch.equal(env.episode_length_buf[~mask], lengths[~mask])
    assert torch.equal(env.get_observations()["actor"], before)  # not recomputed yet
    obs = env.refresh_observations()
    assert obs is env.get_observations()
    assert not torch.allclose(obs["actor"][world], before[world])
    assert not env.step_graph_active  # CPU: always the eager step
    env.reset()


def test_a_changed_physics_step_drops_the_captured_step_graph(
    warp_tracking_env: ManagerBasedRLEnv,
) -> None:
    """A graph of the env step records the physics step's work as it was at the capture: a
    kinematics hook or contact forces added later bump ``Simulator.graph_epoch``, and the
    env then steps eagerly once and captures again instead of replaying the stale graph.
    (mujoco-warp's physics: the graphs are its; CUDA keeps it.)"""
    env = warp_tracking_env
    env.reset()

    class Graph:
        replays = 0

        def replay(self) -> None:
            Graph.replays += 1

    saved = env._step_graph, env._step_graph_epoch, env._eager_steps_before_capture
    try:
        env._step_graph, env._step_graph_epoch = Graph(), env.sim.graph_epoch
        env._graph_step()
        assert Graph.replays == 1  # same epoch: the captured graph is replayed
        ran: list[int] = []
        env.sim.add_kinematics_hook(lambda: ran.append(1))
        steps = int(env.episode_length_buf[0])
        env._graph_step()
        assert Graph.replays == 1 and env._step_graph is None  # dropped, not replayed
        assert int(env.episode_length_buf[0]) == steps + 1 and ran  # an eager step with it
        assert env._eager_steps_before_capture == 0  # the next step captures again
    finally:
        env.sim._kinematics_hooks.pop()
        env._step_graph, env._step_graph_epoch, env._eager_steps_before_capture = saved
    assert callable(env._capture_step)
    env.reset()


def test_before_reset_hooks_see_the_ended_episode_and_drop_the_step_graph(
        tracking_env: ManagerBasedRLEnv) -> None:
    """A before-reset hook is called in the step with its terminations, before the ended
    worlds are reset (what cm-eval records as an episode's last state); adding or removing
    one drops a captured step graph, whose replay would not call it."""
    env = tracking_env
    env.reset()
    seen: list[tuple[torch.Tensor, int]] = []
    hook = lambda dones: seen.append((dones.clone(), int(env.episode_length_buf[0])))  # noqa: E731
    saved = env._step_graph
    env._step_graph = object()  # type: ignore[assignment]  # a captured graph stands in
    remove = env.add_before_reset_hook(hook)
    assert env._step_graph is None
    try:
        env.episode_length_buf[0] = env.max_episode_length - 1  # world 0 times out now
        _, _, dones, _ = env.step(zeros(env))
        ((hooked, length),) = seen
        assert torch.equal(hooked, dones) and bool(dones[0])
        assert length == env.max_episode_length  # before the reset ...
        assert int(env.episode_length_buf[0]) == 0  # ... which followed it
    finally:
        env._step_graph = object()  # type: ignore[assignment]
        remove()
        assert env._step_graph is None
        env._step_graph = saved
    env.step(zeros(env))
    assert len(seen) == 1  # removed
    env.reset()
