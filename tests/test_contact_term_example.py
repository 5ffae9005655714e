"""The worked example of docs/contact_terms.md: a new contact reward is one function plus
one config entry, and it runs inside a contact task like the built-in terms."""

from __future__ import annotations

import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.managers.term_cfg import RewardTermCfg
from contactmimic.registry import get_task


# --- the function (as in docs/contact_terms.md) ---------------------------------------
def gentle_contact(env, command_name: str, max_force: float = 200.0,
                   threshold: float = 1.0) -> torch.Tensor:
    """Fraction of the commanded (body, part) contacts that are made (|F| > threshold)
    and gentle (|F| < max_force); 1 where nothing is commanded (empty sets count as 1)."""
    target = env.command_manager.get_term(command_name).target_labels  # (N, B, P)
    force = env.object.force()  # (N, B, P) newtons
    gentle = ((force > threshold) & (force < max_force)).float() * target
    commanded = target.sum((1, 2))
    return torch.where(commanded > 0, gentle.sum((1, 2)) / commanded.clamp(min=1.0), 1.0)


def hand_count(target: torch.Tensor, force: torch.Tensor, max_force: float) -> list[float]:
    """The rule of the docstring, counted pair by pair."""
    out = []
    for w in range(target.shape[0]):
        commanded = gentle = 0
        for b in range(target.shape[1]):
            for p in range(target.shape[2]):
                if target[w, b, p] > 0.5:
                    commanded += 1
                    gentle += int(1.0 < float(force[w, b, p]) < max_force)
        out.append(gentle / commanded if commanded else 1.0)
    return out


def test_new_contact_term_with_one_config_line() -> None:
    cfg = get_task("Sit-And-Squat").env_cfg()
    # --- the config entry (as in docs/contact_terms.md) --------------------------------
    cfg.rewards["gentle_contact"] = RewardTermCfg(
        gentle_contact, {"command_name": "motion", "max_force": 200.0}, weight=0.5)
    cfg.terminations = {}  # no reset between the reward and the check below
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    env = ManagerBasedRLEnv(cfg, num_envs=3, device="cpu")
    assert "gentle_contact" in env.reward_manager.names
    cmd = env.command_manager.get_term("motion")
    # world 0 and 1 on a seated frame (world 1 commanded off), world 2 standing at frame 0
    seated = int(torch.nonzero(cmd.orig_labels[:, 0, 0])[len(torch.nonzero(
        cmd.orig_labels[:, 0, 0])) // 2])
    env.reset()
    for w, (frame, flip) in enumerate(((seated, False), (seated, True), (0, False))):
        cmd.start_episode(torch.arange(3) == w, frame, flip=flip)
    env.refresh_after_state_write(torch.ones(3, dtype=torch.bool))
    i = env.reward_manager.names.index("gentle_contact")
    seen = set()
    for _ in range(6):
        target = cmd.target_labels.clone()  # what this step's rewards score
        env.robot.set_joint_targets(cmd.joint_pos)
        env.step(torch.zeros(3, env.num_actions))
        value = env.reward_manager.step_values[i] / (0.5 * env.step_dt)
        expected = hand_count(target, env.object.force(), 200.0)
        assert torch.allclose(value, torch.tensor(expected), atol=1e-6), (value, expected)
        seen.update(round(v, 3) for v in expected)
    assert 1.0 in seen  # nothing commanded (worlds 1, 2) counts as 1
