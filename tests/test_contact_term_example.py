"""The worked example of docs/contact_terms.md: a new contact reward is one function plus
one config entry, and it runs inside a contact task like the built-in terms."""

from __future__ import annotations

import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.managers.term_cfg import RewardTermCfg
from contactmimic.registry import get_task


# --- the function (as in docs/contact_terms.md) ---------------------------------------
def gentle_contact(env, command_name: str, max_force: float = 200.0) -> torch.Tensor:
    """Fraction of the commanded (body, part) contacts whose force stays below max_force."""
    target = env.command_manager.get_term(command_name).target_labels  # (N, B, P)
    force = env.object_contacts.force()  # (N, B, P) newtons
    gentle = (force < max_force).float() * target
    return gentle.sum((1, 2)) / target.sum((1, 2)).clamp(min=1.0)


def test_new_contact_term_with_one_config_line() -> None:
    cfg = get_task("Sit-And-Squat").env_cfg()
    # --- the config entry (as in docs/contact_terms.md) --------------------------------
    cfg.rewards["gentle_contact"] = RewardTermCfg(
        gentle_contact, {"command_name": "motion", "max_force": 200.0}, weight=0.5)
    cfg.terminations = {}  # no reset between the reward and the check below
    env = ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    assert "gentle_contact" in env.reward_manager.names
    for _ in range(3):
        env.step(torch.zeros(2, env.num_actions))
    i = env.reward_manager.names.index("gentle_contact")
    value = env.reward_manager.step_values[i] / (0.5 * env.step_dt)
    expected = gentle_contact(env, "motion", 200.0)
    assert torch.all((value >= 0.0) & (value <= 1.0))
    assert torch.allclose(value, expected, atol=1e-6)
