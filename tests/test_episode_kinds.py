"""Label on vs off per kind of episode (``tasks/contact/mdp/episode_kind_stats.py``), the
stand-still curriculum and the critic's episode kind, against counts made by hand: first on tensors
alone, then in Sit-And-Squat on CPU (the reference pose held on the seat with the label on
in one world and flipped off in the other)."""

from __future__ import annotations

import math

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task
from contactmimic.tasks.contact.mdp import contact_terms
from contactmimic.tasks.contact.mdp.episode_kind_stats import EpisodeKindStats

PELVIS, SEAT = 0, 0


def _kinds(names: list[str], of_world: list[str]) -> dict[str, torch.Tensor]:
    return {k: torch.tensor([w == k for w in of_world]) for k in names}


def test_rates_per_kind_match_counts_by_hand() -> None:
    """Three worlds (near_on, near_off, near_on), two bodies x one part, the task pair is
    body 0 only. Step 1: world 0 labelled on and touching, world 1 labelled off and
    touching, world 2 labelled on and not touching; step 2: world 0 labelled off and not
    touching, world 2 labelled on and touching. Body 1 (no task pair) always touches and
    must not count."""
    names = ["near_on", "near_off", "removed"]
    stats = EpisodeKindStats(tuple(names), num_envs=3, step_dt=0.02, device="cpu")
    kinds = _kinds(names, ["near_on", "near_off", "near_on"])
    task = torch.tensor([[1.0], [0.0]])
    labels1 = torch.tensor([[[1.0], [1.0]], [[0.0], [1.0]], [[1.0], [0.0]]])
    touch1 = torch.tensor([[[True], [True]], [[True], [True]], [[False], [True]]])
    labels2 = torch.tensor([[[0.0], [1.0]], [[0.0], [1.0]], [[1.0], [0.0]]])
    touch2 = torch.tensor([[[False], [True]], [[False], [True]], [[True], [True]]])
    stats.count_step(kinds, labels1, touch1, task)
    stats.count_step(kinds, labels2, touch2, task)
    # episodes: world 0 ends by a failure after 10 steps, world 1 by the time-out after 50
    stats.count_episodes(kinds, torch.tensor([True, True, False]),
                         torch.tensor([True, False, False]), torch.tensor([10, 50, 7]))
    logs = {k: float(v) for k, v in stats.window_logs().items()}
    # near_on task pair-steps labelled on: w0 s1 (hit), w2 s1 (miss), w2 s2 (hit) -> 2/3;
    # labelled off: w0 s2 (no contact) -> 0/1
    assert logs["Kind/near_on/hit_rate"] == pytest.approx(2 / 3)
    assert logs["Kind/near_on/false_contact"] == 0.0
    assert logs["Kind/near_on/failure_rate"] == 1.0  # world 0, the only one ended
    assert logs["Kind/near_on/episode_length_s"] == pytest.approx(10 * 0.02)
    # near_off: labelled off twice, touching once
    assert logs["Kind/near_off/false_contact"] == pytest.approx(0.5)
    assert logs["Kind/near_off/failure_rate"] == 0.0
    assert logs["Kind/near_off/episode_length_s"] == pytest.approx(1.0)
    assert "Kind/near_off/hit_rate" not in logs  # its label is never on
    assert "Kind/removed/false_contact" not in logs  # nothing to touch
    assert math.isnan(logs["Kind/removed/failure_rate"])  # no removed episode yet
    # an empty window repeats the last rates; new counts replace them
    again = {k: float(v) for k, v in stats.window_logs().items()}
    assert again["Kind/near_on/hit_rate"] == logs["Kind/near_on/hit_rate"]
    stats.count_step(kinds, labels1, torch.zeros_like(touch1), task)
    assert float(stats.window_logs()["Kind/near_on/hit_rate"]) == 0.0


@pytest.fixture(scope="module")
def sit_env() -> ManagerBasedRLEnv:
    torch.manual_seed(0)
    cfg = get_task("Sit-And-Squat").env_cfg()
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}  # no pushes
    cfg.terminations = {}
    return ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")


def test_on_and_off_are_counted_in_the_env(sit_env) -> None:
    """The seated reference held on the chair: world 0 near + on, world 1 near + off
    (flipped). Both press the seat, so the on world hits and the off world is a false
    contact, step after step."""
    env = sit_env
    cmd = env.command_manager.get_term("motion")
    seated = cmd.clip.contact_labels[:, PELVIS, SEAT].nonzero()[0]
    frame = int(seated[len(seated) // 2])
    env.reset()
    for i, flip in enumerate((False, True)):
        cmd.start_episode(torch.arange(2) == i, frame, flip=flip)
    env.refresh_after_state_write(torch.ones(2, dtype=torch.bool))
    env.robot.set_joint_targets(cmd.joint_pos)
    for _ in range(5):  # the pelvis settles onto the seat
        env.sim.step()
    assert cmd.contacts.in_contact()[:, PELVIS, SEAT].all()
    cmd.window_logs()  # a new window
    for _ in range(3):
        cmd.refresh_state()
    logs = {k: float(v) for k, v in cmd.window_logs().items()}
    assert logs["Kind/near_on/hit_rate"] == 1.0
    assert logs["Kind/near_off/false_contact"] == 1.0
    assert cmd.kind_stats.kinds == ("near_on", "near_off", "removed", "stand")  # no far clip
    # the critic's kind: object present, flipped, far, standing
    kind = contact_terms.episode_kind(env, "motion")
    assert kind.tolist() == [[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]]


def test_stand_episodes_hold_frame_zero_with_the_object(sit_env) -> None:
    """With every episode a stand episode: each world starts at frame 0 (exactly the
    reference time, the object in place, no flip) and its reference does not advance;
    evaluation's start clears the stand flag."""
    env = sit_env
    cmd = env.command_manager.get_term("motion")
    saved = cmd.draw.stand_ratio
    cmd.draw.stand_ratio = 1.0
    try:
        everyone = torch.ones(2, dtype=torch.bool)
        env.reset_worlds(everyone)
        env.refresh_observations()
        assert cmd.stand.all() and not cmd.removed.any() and not cmd.flip.any()
        assert cmd.time_steps.tolist() == [0, 0]
        for _ in range(3):
            env.step(torch.zeros(2, env.num_actions))
        assert cmd.time_steps.tolist() == [0, 0]
        assert torch.equal(cmd.target_labels, cmd.ref_labels[[0, 0]])
        assert contact_terms.episode_kind(env, "motion")[:, 3].tolist() == [1.0, 1.0]
        assert cmd.metrics["variant_stand"].tolist() == [1.0, 1.0]
        cmd.start_episode(everyone, 5)
        assert not cmd.stand.any()
        env.command_manager.compute(env.step_dt)
        assert cmd.time_steps.tolist() == [6, 6]
    finally:
        cmd.draw.stand_ratio = saved
