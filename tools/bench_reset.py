"""What randomising at each episode start costs a reset: a contact task's reset of one world and
of every world, with its randomisation drawn at each reset (the recipes' default) and drawn
once at start-up, on the same machine one after the other.

    python tools/bench_reset.py --task Sit-And-Squat --num-envs 64 --device cpu \
        --append-md docs/benchmarks.md
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import time
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from contactmimic.bench.timing import device_name, sync
from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import checkout_commit, default_warp_cache
from contactmimic.registry import get_task

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg


def main() -> None:
    p = Parser(description=summary(__doc__))
    p.add_argument("--task", default="Sit-And-Squat")
    p.add_argument("--num-envs", type=count(), default=64)
    p.add_argument("--device", default="cpu")
    p.add_argument("--repeats", type=count(), default=20)
    p.add_argument("--append-md", default=None, help="append the result rows to this file")
    args = p.parse_args()
    default_warp_cache()
    rows = [bench(args, mode) for mode in ("reset", "startup")]
    for row in rows:
        print(row)
    if args.append_md:
        with Path(args.append_md).open("a") as f:
            f.write("".join(r + "\n" for r in rows))


def _randomised_at(cfg: EnvCfg, mode: str) -> EnvCfg:
    """The task's config with its reset-time model randomisation drawn at ``mode``."""
    events = {}
    for name, term in cfg.events.items():
        if term.mode == "reset" and getattr(term.func, "model_fields", ()):
            term = dataclasses.replace(term, mode=mode)
        events[name] = term
    cfg.events = events
    return cfg


def bench(args: argparse.Namespace, mode: str) -> str:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

    torch.manual_seed(0)
    cfg = _randomised_at(get_task(args.task).env_cfg(), mode)
    env = ManagerBasedRLEnv(cfg, num_envs=args.num_envs, device=args.device)
    one = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)
    one[0] = True
    every = torch.ones_like(one)
    actions = torch.zeros(env.num_envs, env.num_actions, device=env.device)
    timings = {}
    for label, mask in (("one world", one), ("every world", every)):
        env.reset_worlds(mask, log=False)
        env.step(actions)  # the reset's model fields reach the physics here
        sync(env.device)
        total = 0.0
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            env.reset_worlds(mask, log=False)
            env.step(actions)
            sync(env.device)
            total += time.perf_counter() - t0
        timings[label] = 1000.0 * total / args.repeats
    t0 = time.perf_counter()
    for _ in range(args.repeats):
        env.step(actions)
    sync(env.device)
    step_ms = 1000.0 * (time.perf_counter() - t0) / args.repeats
    env.close()
    when = "each episode start" if mode == "reset" else "start-up only"
    return (f"| {datetime.date.today()} | {checkout_commit()} | {device_name(args.device)} | "
            f"{args.task}, randomisation at {when} | {args.num_envs} | {step_ms:.1f} | "
            f"{timings['one world']:.1f} | {timings['every world']:.1f} |")


if __name__ == "__main__":
    main()
