"""The contact commands' start clearance: the simulator's (``sim/start_clearance.py``) over
all of the scene's objects, its per-episode values logged with the command's metrics
(``start_shift_m``: how far each episode's start was moved; ``start_on_reference``: whether
it fell back to the noiseless reference)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from contactmimic.sim.start_clearance import StartClearance, StartClearanceCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def start_clearance_of(cfg: StartClearanceCfg, env: ManagerBasedRLEnv,
                       metrics: dict[str, torch.Tensor]) -> StartClearance | None:
    """The env's start clearance over all of its scene's objects (None when ``cfg`` is
    off), its per-episode values added to the command's ``metrics``."""
    if not cfg.enabled:
        return None
    clearance = StartClearance(cfg, env.sim, env.robot, tuple(env.scene.objects.values()))
    metrics["start_shift_m"] = clearance.shift_m
    metrics["start_on_reference"] = clearance.on_reference
    return clearance
