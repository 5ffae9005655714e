"""Where the env step spends its time: torch profiler over a few steps (dev tool).

    python tools/profile_env.py --num-envs 4096 --device cuda --steps 10
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("WARP_CACHE_PATH", str(Path.cwd() / ".warp_cache"))

import torch
from torch.profiler import ProfilerActivity, profile

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--task", default="Track-Stand-Squat")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--device", default=None)
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--rows", type=int, default=30)
    args = p.parse_args()
    env = ManagerBasedRLEnv(get_task(args.task).env_cfg(), args.num_envs, args.device)
    act = torch.zeros(args.num_envs, env.num_actions, device=env.device)
    for _ in range(5):
        env.step(act)
    cuda = env.device.startswith("cuda")
    acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
    sections = {
        "physics": env.sim.step,
        "commands": lambda: env.command_manager.compute(env.step_dt),
        "terminations": env.termination_manager.compute,
        "rewards": lambda: env.reward_manager.compute(env.step_dt),
        "reset": lambda: env._reset(env.termination_manager.terminated),
        "observations": env.observation_manager.compute,
    }
    for name, fn in sections.items():
        if cuda:
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        for _ in range(args.steps):
            fn()
        if cuda:
            torch.cuda.synchronize()
        print(f"{name:>14}: {1e3 * (time.perf_counter() - t0) / args.steps:8.3f} ms/step")
    with profile(activities=acts) as prof:
        for _ in range(args.steps):
            env.step(act)
        if cuda:
            torch.cuda.synchronize()
    key = "cuda_time_total" if cuda else "cpu_time_total"
    print(prof.key_averages().table(sort_by=key, row_limit=args.rows))


if __name__ == "__main__":
    main()
