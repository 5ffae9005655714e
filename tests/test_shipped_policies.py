"""Every shipped policy (``policies/<Task>/``) still loads into its task's env as the code
builds it today: the observation layout it was trained on matches term by term (the
runner's load check), its actor acts, and its resume state loads for more training."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from contactmimic.cli.common import init_warp
from contactmimic.rl.policy_loader import PlaySettings, load_policy

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.parent for p in (REPO / "policies").glob("*/policy.pt"))


@pytest.mark.parametrize("folder", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_policy_loads_and_acts_in_todays_env(folder: Path) -> None:
    init_warp("cpu")
    loaded = load_policy(folder / "policy.pt", "cpu",
                         PlaySettings(num_envs=2, obs_noise=False, seed=0))
    env = loaded.env
    try:
        obs = env.get_observations()
        for _ in range(5):
            with torch.inference_mode():
                actions = loaded.policy(obs)
            assert actions.shape == (2, env.num_actions)
            assert torch.isfinite(actions).all() and actions.abs().sum() > 0
            obs, _, _, _ = env.step(actions)
        resume = folder / "resume.pt"
        if resume.exists():  # a run still in training: its state is the shipped actor's
            with torch.inference_mode():
                shipped = loaded.policy(obs)
            loaded.runner.load(str(resume), map_location="cpu")
            policy = loaded.runner.get_inference_policy(device="cpu")
            with torch.inference_mode():
                assert torch.equal(policy(obs), shipped)
    finally:
        env.close()


def test_a_policy_is_shipped() -> None:
    assert SHIPPED, "no policies/<Task>/policy.pt in the checkout"
