"""The env step builds no tensor from host data once it has run (CPU stand-in for what a
CUDA graph of the step needs: a host-to-device copy inside the step cannot be captured, and
the step then falls back to the eager path). Checked on mujoco-warp physics, the engine a
card runs, through a step in which worlds reset (the reset events, the start clearance and
the command's draws all run inside it)."""

from __future__ import annotations

import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task


@pytest.fixture(scope="module")
def warp_sit_env() -> Iterator[ManagerBasedRLEnv]:
    torch.manual_seed(0)
    cfg = get_task("Sit-And-Squat").env_cfg()
    cfg.sim.physics = "mujoco-warp"
    env = ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    yield env
    env.close()


@contextmanager
def host_tensors() -> Iterator[list[str]]:
    """Record where a tensor is made from host data (not from a tensor)."""
    seen: list[str] = []
    originals: dict[str, Callable[..., Any]] = {
        name: getattr(torch, name) for name in ("tensor", "as_tensor", "from_numpy")}

    def wrap(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def made(data: Any, *args: Any, **kwargs: Any) -> Any:
            frame = traceback.extract_stack(limit=2)[0]
            # warp's to_torch wraps a CPU array through numpy: a zero-copy view, made
            # from __cuda_array_interface__ on a card
            view = frame.filename.endswith(("warp/_src/torch.py", "warp/torch.py"))
            if not isinstance(data, torch.Tensor) and not view:
                seen.append(f"torch.{name} at {frame.filename}:{frame.lineno}")
            return fn(data, *args, **kwargs)
        return made

    for name, fn in originals.items():
        setattr(torch, name, wrap(name, fn))
    try:
        yield seen
    finally:
        for name, fn in originals.items():
            setattr(torch, name, fn)


def _end_episode(env: ManagerBasedRLEnv, world: int) -> None:
    """World ``world``'s reference at its clip's last frame: the next step resets it."""
    cmd = env.command_manager.get_term("motion")
    cmd.time_steps[world] = cmd.num_frames - 1
    cmd.stand[world] = False
    cmd.refresh_frame()


def test_a_step_with_resets_makes_no_tensor_from_host_data(
        warp_sit_env: ManagerBasedRLEnv) -> None:
    env = warp_sit_env
    actions = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(2):  # the first steps build the env's constants
        _end_episode(env, 0)
        env.step(actions)
    _end_episode(env, 0)
    _end_episode(env, 1)
    with host_tensors() as seen:
        _, _, dones, _ = env.step(actions)
    assert bool(dones.all())  # both worlds reset inside the step
    assert seen == [], "host data made into tensors inside the step:\n" + "\n".join(seen)
