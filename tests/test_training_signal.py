"""What a contact episode trains: the share of env steps each kind of episode takes (stand
episodes as long as the motion episodes they replace), the per-body label match against
hand counts, and the reset draw itself (flip, removal, stand, far) against its
probabilities, tightly enough to catch one of them off by a third."""

from __future__ import annotations

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.mdp import contact_math
from contactmimic.registry import get_task
from contactmimic.tasks.contact.mdp import contact_terms


def _pairs(bodies: int, parts: int, on: dict[tuple[int, int], int]) -> torch.Tensor:
    t = torch.zeros(1, bodies, parts)
    for (b, p), v in on.items():
        t[0, b, p] = float(v)
    return t


def test_body_label_match_by_hand() -> None:
    """12 bodies x 3 parts. Label off everywhere, the pelvis (body 0) on the seat (part 0):
    per body TNR 11/12, balanced (1 + 11/12) / 2; over pairs (1 + 35/36) / 2."""
    target = _pairs(12, 3, {})
    actual = _pairs(12, 3, {(0, 0): 1})
    assert float(contact_math.body_label_match(target, actual)) == pytest.approx(
        (1 + 11 / 12) / 2)
    assert float(contact_math.label_match(target, actual)) == pytest.approx((1 + 35 / 36) / 2)
    # pelvis labelled on the seat: touching the seat is right, touching the backrest only is
    # a miss (TPR 0) and leaves every unlabelled body right (TNR 1)
    target = _pairs(12, 3, {(0, 0): 1})
    assert float(contact_math.body_label_match(target, _pairs(12, 3, {(0, 0): 1}))) == 1.0
    assert float(contact_math.body_label_match(target, _pairs(12, 3, {(0, 1): 1}))) == 0.5
    # two bodies labelled, one hits; a third, unlabelled, touches the backrest:
    # TPR 1/2, TNR 9/10; tp_fp: 1/2 - 2 * 1/10
    target = _pairs(12, 3, {(0, 0): 1, (3, 0): 1})
    actual = _pairs(12, 3, {(0, 0): 1, (5, 1): 1})
    assert float(contact_math.body_label_match(target, actual)) == pytest.approx(
        (0.5 + 0.9) / 2)
    assert float(contact_math.body_label_match(target, actual, "tp_fp", 2.0)) == pytest.approx(
        0.5 - 2 * 0.1)
    # a labelled body touching its part and another one counts right once
    target = _pairs(2, 2, {(0, 0): 1})
    actual = _pairs(2, 2, {(0, 0): 1, (0, 1): 1})
    assert float(contact_math.body_label_match(target, actual)) == 1.0


@pytest.fixture(scope="module")
def sit_env() -> ManagerBasedRLEnv:
    torch.manual_seed(3)
    cfg = get_task("Sit-And-Squat").env_cfg()
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    cfg.terminations = {k: v for k, v in cfg.terminations.items() if v.time_out}
    cfg.log_interval_steps = 10**6  # one log window: the test reads it at its end
    return ManagerBasedRLEnv(cfg, num_envs=64, device="cpu")


def test_the_reward_term_is_per_body_in_the_env(sit_env: ManagerBasedRLEnv) -> None:
    """The term as configured reads the env's labels and contacts per body."""
    env = sit_env
    assert env.cfg.rewards["contact_label_match"].params["over"] == "body"
    cmd = env.command_manager.get_term("motion")
    target, actual = cmd.target_labels, contact_terms.actual_contact(env)
    r = contact_terms.contact_label_match(env, "motion", over="body")
    assert torch.equal(r, contact_math.body_label_match(target, actual))
    pair = contact_terms.contact_label_match(env, "motion", over="pair")
    assert torch.equal(pair, contact_math.label_match(target, actual))


def test_stand_episodes_take_stand_ratio_of_the_steps(sit_env: ManagerBasedRLEnv) -> None:
    """Zero actions over many episodes (only time-outs end them): stand episodes last as long
    as the motion episodes they replace, so their share of the env steps is stand_ratio
    (0.2), not the ~half a stand world held for the whole episode would take; the logged
    step shares sum to 1 and equal the counted steps per kind."""
    env = sit_env
    cmd = env.command_manager.get_term("motion")
    env.reset()
    cmd.window_logs()
    steps = {k: 0.0 for k in cmd.kind_stats.kinds}
    lengths = []
    actions = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(300):
        kinds = cmd._episode_kinds()
        for k in steps:
            steps[k] += float(kinds[k].sum())
        stand_left = cmd.stand_steps_left.clone()
        was_stand = cmd.stand.clone()
        _, _, dones, _ = env.step(actions)
        ended_stand = dones.bool() & was_stand
        lengths += stand_left[ended_stand].tolist()
    logs = cmd.window_logs()
    total = sum(steps.values())
    for k, v in steps.items():
        assert float(logs[f"Kind/{k}/step_share"]) == pytest.approx(v / total, abs=5e-3)
    share = steps["stand"] / total
    assert 0.12 < share < 0.30, share  # held for 15 s it would be ~0.5
    # every stand episode ended when its count ran out (the termination reads the count
    # before this step's reference update)
    assert lengths and all(n == 0 for n in lengths)


def test_a_stand_episode_ends_after_its_drawn_length(sit_env: ManagerBasedRLEnv) -> None:
    env = sit_env
    cmd = env.command_manager.get_term("motion")
    env.reset()
    world = torch.nonzero(cmd.stand)[0, 0]
    left = int(cmd.stand_steps_left[world])
    assert 1 <= left <= cmd.num_frames - 1
    actions = torch.zeros(env.num_envs, env.num_actions)
    for k in range(left + 1):  # as long as a motion episode from the drawn start frame
        _, _, dones, _ = env.step(actions)
        assert bool(dones[world]) == (k == left)
        assert int(cmd.time_steps[world]) == 0 or k == left  # then a new episode's start


def test_the_reset_draw_follows_its_probabilities(sit_env: ManagerBasedRLEnv) -> None:
    """The sampler itself over 64 x 60 resets: stand 0.2; removed 0.3 of the rest; flip 0.2
    of what is left. Bounds of about four standard errors: a probability off by a third
    (stand 0.133 / 0.267, removed 0.2 / 0.4, flip 0.133 / 0.267) falls outside."""
    env = sit_env
    cmd = env.command_manager.get_term("motion")
    assert (cmd.draw.stand_ratio, cmd.draw.p_remove, cmd.draw.p_flip) == (0.2, 0.3, 0.2)
    every = torch.ones(env.num_envs, dtype=torch.bool)
    stand = removed = flip = moving = kept = 0.0
    draws = 60
    for _ in range(draws):
        cmd._resample(every)
        stand += float(cmd.stand.sum())
        moving_now = ~cmd.stand
        moving += float(moving_now.sum())
        removed += float((cmd.removed & moving_now).sum())
        kept_now = moving_now & ~cmd.removed
        kept += float(kept_now.sum())
        flip += float((cmd.flip & kept_now).sum())
        assert not (cmd.stand & (cmd.removed | cmd.flip)).any()
        assert not (cmd.removed & cmd.flip).any()
    n = env.num_envs * draws
    assert abs(stand / n - 0.2) < 0.026
    assert abs(removed / moving - 0.3) < 0.034
    assert abs(flip / kept - 0.2) < 0.036
    env.reset()


def test_mode_option_sets_the_label_match_mode() -> None:
    """``cm-train --mode`` on a motion task replaces the motion's mode (paper Table 7) in its
    reward; left out, the motion's own."""
    spec = get_task("Sit-And-Squat")
    assert spec.env_cfg().rewards["contact_label_match"].params["mode"] == "balanced"
    cfg = spec.env_cfg(mode="tp_fp")
    assert cfg.rewards["contact_label_match"].params["mode"] == "tp_fp"
    with pytest.raises(ContactMimicError, match="takes no --mode"):
        get_task("Sit-And-Squat-Keypoint-Only").check_options({"mode": "tp_fp"})
