"""Helpers shared by tests: an actor whose export cannot pass by accident, and a fake
installed distribution declaring entry points."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

import torch

from contactmimic.registry import get_task
from contactmimic.rl.runner import ContactMimicRunner


def perturbed_actor(env: Any, task: str, seed: int, obs_scale: float, obs_shift: float,
                    weight_noise: float) -> Any:
    """``task``'s actor on ``env`` with non-trivial normaliser statistics (fed the env's
    observations scaled and shifted) and weights moved off their initialisation, so a graph
    that drops the normaliser or a layer gives other actions. In eval mode."""
    torch.manual_seed(seed)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints its model summaries
        runner = ContactMimicRunner(env, get_task(task).runner_cfg().to_rsl_rl(),
                                    log_dir=None, device="cpu")
    actor = runner.alg.get_policy()
    obs = env.get_observations()
    actor.train()
    for _ in range(3):
        actor.update_normalization(obs.apply(lambda t: t * obs_scale + obs_shift))
    with torch.no_grad():
        for p in actor.mlp.parameters():
            p.add_(torch.randn_like(p) * weight_noise)
    actor.eval()
    return actor


def fake_distribution(root: Path, name: str, entry_points: str) -> None:
    """An installed distribution ``name`` 0.1 under ``root`` (put ``root`` on PYTHONPATH)
    whose ``entry_points.txt`` is ``entry_points``."""
    dist = root / f"{name.replace('-', '_')}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(entry_points)
