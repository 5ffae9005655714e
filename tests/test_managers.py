"""Manager arithmetic on a tiny fake env (no simulator): observation noise / clip / scale
and concatenation, reward weighting and episode sums, terminations vs time-outs, interval
events, action mapping, command logs and term parameter validation."""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import pytest
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.action_manager import ActionManager, JointPositionActionCfg
from contactmimic.managers.base import ResolvedTerm
from contactmimic.managers.command_manager import CommandManager, CommandTerm
from contactmimic.managers.event_manager import EventManager
from contactmimic.managers.observation_manager import ObservationManager
from contactmimic.managers.reward_manager import RewardManager
from contactmimic.managers.term_cfg import (
    CommandTermCfg,
    EventTermCfg,
    ObservationGroupCfg,
    ObservationTermCfg,
    RewardTermCfg,
    TermCfg,
    TerminationTermCfg,
    UniformNoiseCfg,
)
from contactmimic.managers.termination_manager import TerminationManager

N = 3


def fake_env(**extra: Any) -> SimpleNamespace:
    env = SimpleNamespace(
        num_envs=N,
        device="cpu",
        max_episode_length_s=2.0,
        step_dt=0.5,
        value=torch.tensor([[1.0, -2.0], [3.0, 4.0], [-5.0, 6.0]]),  # (N, 2)
        flag=torch.zeros(N, dtype=torch.bool),
        timeout=torch.zeros(N, dtype=torch.bool),
    )
    env.__dict__.update(extra)
    return env


def mask(*bits: int) -> torch.Tensor:
    return torch.tensor([bool(b) for b in bits])


# observation terms ------------------------------------------------------------------
def obs_value(env: Any) -> torch.Tensor:
    return env.value


def obs_scaled(env: Any, factor: float) -> torch.Tensor:
    return env.value[:, :1] * factor


def obs_3d(env: Any) -> torch.Tensor:
    return torch.arange(N * 2 * 2, dtype=torch.float32).reshape(N, 2, 2)


def test_observation_concatenation_order_and_layout() -> None:
    env = fake_env()
    groups = {
        "policy": ObservationGroupCfg(
            {
                "b": ObservationTermCfg(obs_scaled, {"factor": 10.0}),
                "a": ObservationTermCfg(obs_value),
                "c": ObservationTermCfg(obs_3d),  # flattened to 4 columns
            }
        )
    }
    om = ObservationManager(groups, env)
    out = om.compute()
    assert out.batch_size == torch.Size([N])
    x = out["policy"]
    assert x.shape == (N, 1 + 2 + 4)
    assert torch.equal(x[:, :1], env.value[:, :1] * 10.0)  # config order, not sorted
    assert torch.equal(x[:, 1:3], env.value)
    assert torch.equal(x[:, 3:], obs_3d(env).reshape(N, 4))
    assert om.describe() == {"policy": [("b", 1), ("a", 2), ("c", 4)]}


def test_observation_clip_then_scale() -> None:
    env = fake_env()
    term = ObservationTermCfg(obs_value, clip=(-2.0, 3.0), scale=0.5)
    x = ObservationManager({"g": ObservationGroupCfg({"v": term})}, env).compute_group("g")
    assert torch.equal(x, env.value.clamp(-2.0, 3.0) * 0.5)


def test_observation_noise_only_with_corruption() -> None:
    env = fake_env(value=torch.zeros(N, 1000))
    term = ObservationTermCfg(obs_value, noise=UniformNoiseCfg(-0.1, 0.3), scale=2.0)
    noisy = ObservationManager({"g": ObservationGroupCfg({"v": term})}, env).compute_group("g")
    # noise is added before the scale: uniform in [-0.1, 0.3] * 2
    assert noisy.min() >= -0.2 and noisy.max() <= 0.6
    assert noisy.min() < -0.15 and noisy.max() > 0.55  # spans the range
    assert noisy.mean().item() == pytest.approx(0.2, abs=0.02)
    clean_cfg = ObservationGroupCfg({"v": term}, enable_corruption=False)
    clean = ObservationManager({"g": clean_cfg}, env).compute_group("g")
    assert torch.equal(clean, torch.zeros(N, 1000))


# rewards ----------------------------------------------------------------------------
def rew_ones(env: Any) -> torch.Tensor:
    return torch.ones(env.num_envs)


def rew_value(env: Any, col: int) -> torch.Tensor:
    return env.value[:, col]


def test_reward_weighting_times_dt_and_episode_sums() -> None:
    env = fake_env()
    terms = {
        "alive": RewardTermCfg(rew_ones, weight=2.0),
        "track": RewardTermCfg(rew_value, {"col": 1}, weight=-0.5),
        "off": RewardTermCfg(rew_ones, weight=0.0),  # dropped
    }
    rm = RewardManager(terms, env)
    assert rm.names == ["alive", "track"]
    dt = 0.25
    r = rm.compute(dt)
    expected = 2.0 * dt + (-0.5 * dt) * env.value[:, 1]
    assert torch.allclose(r, expected)
    rm.compute(dt)
    assert torch.allclose(rm.episode_sums[0], torch.full((N,), 2 * 2.0 * dt))
    assert torch.allclose(rm.episode_sums[1], 2 * (-0.5 * dt) * env.value[:, 1])
    logs = rm.reset(mask(1, 0, 1))
    # per second of episode (max_episode_length_s = 2)
    assert torch.allclose(logs["Episode_Reward/alive"], torch.full((N,), 2 * 2.0 * dt / 2.0))
    assert set(logs) == {"Episode_Reward/alive", "Episode_Reward/track"}
    # only the reset worlds are cleared
    assert torch.equal(rm.episode_sums[:, 0], torch.zeros(2))
    assert torch.equal(rm.episode_sums[:, 2], torch.zeros(2))
    assert rm.episode_sums[0, 1] == pytest.approx(1.0)
    # the buffer is re-zeroed each step, not accumulated
    assert torch.allclose(rm.compute(dt), expected)


# terminations -----------------------------------------------------------------------
def term_flag(env: Any) -> torch.Tensor:
    return env.flag


def term_timeout(env: Any) -> torch.Tensor:
    return env.timeout


def test_terminations_separate_time_outs() -> None:
    env = fake_env()
    tm = TerminationManager(
        {
            "fell": TerminationTermCfg(term_flag),
            "time_out": TerminationTermCfg(term_timeout, time_out=True),
        },
        env,
    )
    env.flag[:] = mask(1, 0, 0)
    env.timeout[:] = mask(0, 1, 0)
    dones = tm.compute()
    assert torch.equal(dones, mask(1, 1, 0))
    assert torch.equal(tm.terminated, mask(1, 0, 0))
    assert torch.equal(tm.time_outs, mask(0, 1, 0))
    logs = tm.reset(dones)
    assert torch.equal(logs["Episode_Termination/fell"], torch.tensor([1.0, 0.0, 0.0]))
    assert torch.equal(logs["Episode_Termination/time_out"], torch.tensor([0.0, 1.0, 0.0]))
    # both at once: a failure and a time-out; the next compute starts from scratch
    env.flag[:] = mask(0, 0, 1)
    env.timeout[:] = mask(0, 0, 1)
    assert torch.equal(tm.compute(), mask(0, 0, 1))
    assert torch.equal(tm.terminated, mask(0, 0, 1))
    assert torch.equal(tm.time_outs, mask(0, 0, 1))


# events -----------------------------------------------------------------------------
def recorder(calls: list[torch.Tensor]) -> Any:
    def event(env: Any, env_mask: torch.Tensor, tag: str = "") -> None:
        assert env_mask.dtype == torch.bool and env_mask.shape == (env.num_envs,)
        calls.append(env_mask.clone())

    return event


def test_interval_events_fire_on_schedule_with_masks() -> None:
    env = fake_env()
    calls: list[torch.Tensor] = []
    cfg = EventTermCfg(
        recorder(calls), {"tag": "push"}, mode="interval", interval_range_s=(1.0, 1.0)
    )
    em = EventManager({"push": cfg}, env)
    dt = 0.25  # exact in binary: fires every 4th step
    fired = []
    for step in range(1, 13):
        em.apply("interval", dt=dt)
        fired.append(calls[-1])
        if step == 2:
            em.reset(mask(1, 0, 0))  # world 0 restarts its countdown
    assert len(calls) == 12  # called every step, with the mask of the worlds that fire
    when = {s + 1: m for s, m in enumerate(fired) if m.any()}
    assert sorted(when) == [4, 6, 8, 10, 12]
    assert torch.equal(when[4], mask(0, 1, 1))
    assert torch.equal(when[6], mask(1, 0, 0))
    assert torch.equal(when[8], mask(0, 1, 1))
    assert torch.equal(when[10], mask(1, 0, 0))


def test_interval_draws_are_per_world_and_in_range() -> None:
    env = fake_env(num_envs=200)
    calls: list[torch.Tensor] = []
    cfg = EventTermCfg(recorder(calls), mode="interval", interval_range_s=(1.0, 3.0))
    em = EventManager({"push": cfg}, env)
    left = em.time_left["push"]
    assert left.min() >= 1.0 and left.max() <= 3.0
    assert left.std() > 0.3  # drawn per world


def test_startup_and_reset_events_get_masks() -> None:
    env = fake_env()
    startup: list[torch.Tensor] = []
    reset: list[torch.Tensor] = []
    em = EventManager(
        {
            "material": EventTermCfg(recorder(startup), mode="startup"),
            "state": EventTermCfg(recorder(reset), mode="reset"),
        },
        env,
    )
    em.apply("startup")
    assert len(startup) == 1 and startup[0].all() and not reset
    em.apply("reset", mask(0, 1, 0))
    assert len(reset) == 1 and torch.equal(reset[0], mask(0, 1, 0))
    em.apply("interval", dt=1.0)  # no interval terms: nothing happens
    assert len(startup) == 1 and len(reset) == 1


def test_interval_event_needs_a_range() -> None:
    with pytest.raises(ValueError, match="interval_range_s"):
        EventManager({"push": EventTermCfg(recorder([]), mode="interval")}, fake_env())


# actions ----------------------------------------------------------------------------
def action_env() -> SimpleNamespace:
    targets: list[torch.Tensor] = []
    robot = SimpleNamespace(
        joint_names=("a", "b"), set_joint_targets=lambda t: targets.append(t.clone())
    )
    return fake_env(
        robot=robot, targets=targets, default_joint_pos=torch.tensor([[0.1, 0.2]]).repeat(N, 1)
    )


def test_joint_position_action_offset_scale_and_reset() -> None:
    env = action_env()
    env.default_joint_pos[1] += 0.05  # a per-world calibration offset reaches the targets
    cfg = JointPositionActionCfg(joint_names=("a", "b"), scale=(0.5, 2.0))
    am = ActionManager({"joint_pos": cfg}, env)
    assert am.total_dim == 2
    a = torch.tensor([[1.0, 1.0], [1.0, -1.0], [0.0, 0.0]])
    am.process(a)
    am.apply()
    assert torch.allclose(env.targets[-1], env.default_joint_pos + a * torch.tensor([0.5, 2.0]))
    am.process(2 * a)
    assert torch.equal(am.prev_action, a) and torch.equal(am.action, 2 * a)
    am.reset(mask(1, 0, 0))
    assert torch.equal(am.action[0], torch.zeros(2)) and torch.equal(am.action[1], 2 * a[1])
    assert torch.equal(am.prev_action[0], torch.zeros(2))
    with pytest.raises(ContactMimicError, match="expects 2"):
        am.process(torch.zeros(N, 3))


def test_joint_position_action_checks_joint_order() -> None:
    cfg = JointPositionActionCfg(joint_names=("b", "a"), scale=1.0)
    with pytest.raises(ContactMimicError, match="joint_names must match"):
        ActionManager({"joint_pos": cfg}, action_env())
    cfg = JointPositionActionCfg(joint_names=("a", "b"), scale=(1.0, 2.0, 3.0))
    with pytest.raises(ContactMimicError, match="scale has 3 values for 2 joints"):
        ActionManager({"joint_pos": cfg}, action_env())


# commands ---------------------------------------------------------------------------
class CounterCommand(CommandTerm):
    def __init__(self, cfg: CounterCommandCfg, env: Any) -> None:
        super().__init__(cfg, env)
        self.value = torch.full((self.num_envs, 1), cfg.start)
        self.metrics["err"] = torch.zeros(self.num_envs)
        self.resampled: list[torch.Tensor] = []

    @property
    def command(self) -> torch.Tensor:
        return self.value

    def _resample(self, env_mask: torch.Tensor) -> None:
        self.resampled.append(env_mask.clone())
        self.value[env_mask] = 0.0

    def _update(self) -> None:
        self.value += 1.0
        self.metrics["err"] += 0.5


@dataclass(kw_only=True)
class CounterCommandCfg(CommandTermCfg):
    class_type: type[Any] = CounterCommand
    start: float = 0.0

    def validate(self) -> None:
        if self.start < 0:
            raise ContactMimicError(f"CounterCommandCfg.start is {self.start}; give 0 or more")


def test_command_manager_updates_resamples_and_logs() -> None:
    env = fake_env()
    with pytest.raises(ContactMimicError, match="start is -1"):  # validated at build
        CommandManager({"count": CounterCommandCfg(start=-1.0)}, env)
    cm = CommandManager({"count": CounterCommandCfg(start=10.0)}, env)
    cm.compute(0.02)
    cm.compute(0.02)
    assert torch.equal(cm.get_command("count"), torch.full((N, 1), 12.0))
    logs = cm.reset(mask(0, 1, 0))
    assert torch.equal(logs["Metrics/count/err"], torch.full((N,), 1.0))  # before clearing
    term = cm.get_term("count")
    assert torch.equal(term.metrics["err"], torch.tensor([1.0, 0.0, 1.0]))
    assert torch.equal(term.resampled[-1], mask(0, 1, 0))
    assert torch.equal(cm.get_command("count")[:, 0], torch.tensor([12.0, 0.0, 12.0]))


# parameter validation ---------------------------------------------------------------
def needs_std(env: Any, std: float, bias: float = 0.0) -> torch.Tensor:
    return torch.full((env.num_envs,), std + bias)


def takes_kwargs(env: Any, **params: Any) -> torch.Tensor:
    return torch.full((env.num_envs,), float(len(params)))


def test_unknown_parameter_is_rejected() -> None:
    cfg = RewardTermCfg(needs_std, {"std": 1.0, "sdt": 2.0})
    with pytest.raises(ContactMimicError) as info:
        RewardManager({"track": cfg}, fake_env())
    msg = str(info.value)
    assert "'track'" in msg and "needs_std()" in msg and "'sdt'" in msg
    assert "['bias', 'std']" in msg  # what it does take
    assert "\n" not in msg


def test_missing_parameter_is_rejected() -> None:
    cfg = TerminationTermCfg(needs_std, {"bias": 1.0})
    with pytest.raises(ContactMimicError, match=r"term 'fell': missing parameter\(s\) \['std'\]"):
        TerminationManager({"fell": cfg}, fake_env())
    obs = ObservationGroupCfg({"v": ObservationTermCfg(needs_std)})
    with pytest.raises(ContactMimicError, match=r"term 'actor/v': missing"):
        ObservationManager({"actor": obs}, fake_env())


def test_valid_parameters_and_kwargs_terms() -> None:
    env = fake_env()
    assert torch.equal(
        ResolvedTerm("a", TermCfg(needs_std, {"std": 2.0}), env)(env), 2.0 * torch.ones(N)
    )
    term = ResolvedTerm("k", TermCfg(takes_kwargs, {"x": 1, "y": 2}), env)
    assert torch.equal(term(env), 2.0 * torch.ones(N))


class StatefulTerm:
    def __init__(self, cfg: TermCfg, env: Any) -> None:
        self.count = torch.zeros(env.num_envs)
        self.cfg = cfg
        self.resets: list[torch.Tensor] = []

    def __call__(self, env: Any, step: float) -> torch.Tensor:
        self.count += step
        return self.count.clone()

    def reset(self, env_mask: torch.Tensor) -> None:
        self.resets.append(env_mask.clone())
        self.count[env_mask] = 0.0


def test_class_terms_are_built_once_and_reset() -> None:
    env = fake_env()
    rm = RewardManager({"s": RewardTermCfg(StatefulTerm, {"step": 1.0}, weight=1.0)}, env)
    rm.compute(1.0)
    assert torch.equal(rm.compute(1.0), torch.full((N,), 2.0))
    rm.reset(mask(0, 0, 1))
    impl = rm.terms[0].impl
    assert isinstance(impl, StatefulTerm) and torch.equal(impl.resets[0], mask(0, 0, 1))
    assert torch.equal(rm.compute(1.0), torch.tensor([3.0, 3.0, 1.0]))


def test_motion_command_configs_name_the_bad_field() -> None:
    from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommandCfg

    base = {"clip_path": "c.npz", "anchor_body": "torso_link", "body_names": ("pelvis",)}
    ContactMotionCommandCfg(**base, p_flip=0.2).validate()
    cases = [
        ({"p_flip": 1.5}, "ContactMotionCommandCfg.p_flip is 1.5"),
        ({"p_remove": -0.1}, "ContactMotionCommandCfg.p_remove is -0.1"),
        ({"pose_range": {"height": (0.0, 1.0)}}, "pose_range has axis 'height'"),
        ({"velocity_range": {"x": (0.5, -0.5)}}, "velocity_range['x'] is (0.5, -0.5)"),
        ({"joint_position_range": (0.1, -0.1)}, "joint_position_range is (0.1, -0.1)"),
        ({"bin_duration_s": 0.0}, "bin_duration_s is 0.0"),
        ({"body_names": ()}, "body_names is empty"),
    ]
    for change, message in cases:
        cfg = ContactMotionCommandCfg(**{**base, **change})
        with pytest.raises(ContactMimicError) as err:
            cfg.validate()
        assert message in str(err.value) and "\n" not in str(err.value), (change, err.value)
