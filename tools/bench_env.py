"""Benchmark: raw physics vs full env step (and optionally one PPO iteration) of a task.

    python tools/bench_env.py --task Track-Stand-Squat --num-envs 4096 --device cuda \
        --steps 200 --ppo-iterations 5 --append-md docs/benchmarks.md

Raw physics = ``Simulator.step`` (decimation substeps, CUDA graph on GPU) of the task's own
scene with fixed servo targets; full env = ``env.step`` (actions, physics, commands,
rewards, terminations, resets, observations). Both are timed after a warm-up that compiles
every kernel, with the device synchronised around each timed block.

``--physics mujoco mujoco-warp`` times each engine in turn in the same process (one row
each, and the ratios of the first to the others); ``--threads`` sets the threads stepping
the worlds with physics mujoco, ``--torch-threads`` torch's CPU threads.

Multi-GPU (one policy over N cards, as ``cm-train --distributed`` trains it): run the same
tool under torchrun with ``--distributed``; every rank steps ``--num-envs`` worlds on
``cuda:LOCAL_RANK``, the ranks start each timed block together and the slowest rank's time
counts; steps/s and PPO samples/s are those of all ranks together. ``--nproc-per-node 1``
gives the 1-GPU figure in the same form:

    torchrun --standalone --nproc-per-node 2 tools/bench_env.py --distributed \
        --num-envs 4096 --steps 200 --ppo-iterations 5 --append-md docs/benchmarks.md
"""

from __future__ import annotations

import argparse
import datetime
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from contactmimic.bench.timing import device_name, slowest, start_together, sync, timed
from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import checkout_commit, cpu_torch_threads, default_warp_cache
from contactmimic.registry import get_task
from contactmimic.rl.distributed import DistContext, setup_distributed
from contactmimic.sim.physics_choice import PHYSICS_ENGINES, check_physics


def main() -> None:
    p = Parser(description=summary(__doc__))
    p.add_argument("--task", default="Track-Stand-Squat")
    p.add_argument("--num-envs", type=count(), default=64)
    p.add_argument("--device", default=None)
    p.add_argument("--steps", type=count(), default=100)
    p.add_argument("--warmup", type=count(0), default=10)
    p.add_argument("--ppo-iterations", type=count(0), default=0)
    p.add_argument("--append-md", default=None, help="append a result row to this Markdown file")
    p.add_argument("--json", default=None, help="write the result as JSON here")
    p.add_argument("--commit", default=None, help="commit to record (default: git's HEAD)")
    p.add_argument("--distributed", action="store_true",
                   help="under torchrun: every rank its own worlds on cuda:LOCAL_RANK, PPO "
                   "with rsl-rl's multi-GPU path (see the module doc)")
    p.add_argument("--profile", default=None, metavar="PATH",
                   help="also profile --profile-steps env steps (torch profiler, CUDA kernels "
                   "on a card) and write the kernels by time and the launches per step here")
    p.add_argument("--profile-steps", type=count(), default=5)
    graph = p.add_mutually_exclusive_group()
    graph.add_argument("--step-graph", dest="step_graph", action="store_true", default=None,
                       help="CUDA: replay the whole env step as one CUDA graph (the default, "
                       "as EnvCfg.capture_step_graph)")
    graph.add_argument("--eager-step", dest="step_graph", action="store_false",
                       help="CUDA: launch the env step's torch work eagerly, only the physics "
                       "substeps as a graph")
    p.add_argument("--physics", nargs="+", choices=PHYSICS_ENGINES, default=None,
                   help="the engines to time, in turn (default: the device's)")
    p.add_argument("--threads", type=count(), default=None,
                   help="threads stepping the worlds with physics mujoco (default: the cores)")
    p.add_argument("--torch-threads", type=count(), default=None,
                   help="torch's CPU threads (default on a CPU: 1, as the CLIs)")
    args = p.parse_args()
    default_warp_cache()  # warp reads it when it initialises, at the first kernel
    if args.torch_threads:
        torch.set_num_threads(args.torch_threads)
    elif (args.device or "cpu") == "cpu":
        cpu_torch_threads("cpu")  # as the CLIs run on a CPU

    ranks = setup_distributed(args.distributed, args.device)
    results = [bench(args, ranks, check_physics(physics, ranks.device))
               for physics in (args.physics or [None])]
    if not ranks.is_main:
        return
    first = results[0]
    for other in results[1:]:
        for key in ("raw_physics_steps_per_s", "env_steps_per_s", "ppo_samples_per_s"):
            if key in first and key in other:
                first[f"{key}_over_{other['physics']}"] = first[key] / other[key]
    print(json.dumps(results if len(results) > 1 else first, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(results if len(results) > 1 else first,
                                              indent=2))
    for result in results:
        if args.append_md and args.distributed:
            _append_multi_gpu_row(args.append_md, result)
        elif args.append_md:
            _append_row(args.append_md, result)


def bench(args: argparse.Namespace, ranks: DistContext, physics: str) -> dict[str, Any]:
    """Raw physics, env step (and PPO iterations) of one engine."""
    device = ranks.device
    spec = get_task(args.task)
    t_build = time.perf_counter()
    env_cfg = spec.env_cfg()
    env_cfg.seed += ranks.rank
    env_cfg.sim.physics, env_cfg.sim.threads = physics, args.threads
    if args.step_graph is not None:
        env_cfg.capture_step_graph = args.step_graph
    env = spec.make_env(env_cfg, num_envs=args.num_envs, device=device)
    actions = torch.zeros(args.num_envs, env.num_actions, device=env.device)

    def env_step() -> None:
        actions.normal_(0.0, 0.3)
        env.step(actions)

    for _ in range(args.warmup):
        env.sim.step()
        env_step()
    sync(device)
    build_s = time.perf_counter() - t_build

    raw_s = timed(env.sim.step, args.steps, device, ranks)
    env_s = timed(env_step, args.steps, device, ranks)
    n = args.num_envs * ranks.world_size  # the worlds of all ranks
    card = device_name(device)
    result = {
        "date": datetime.date.today().isoformat(),
        "task": args.task,
        "device": card if ranks.world_size == 1 else f"{ranks.world_size} x {card}",
        "world_size": ranks.world_size,
        "num_envs_per_rank": args.num_envs,
        "num_envs": n,
        "decimation": env.cfg.sim.decimation,
        "steps": args.steps,
        "raw_physics_steps_per_s": n * args.steps / raw_s,
        "env_steps_per_s": n * args.steps / env_s,
        "raw_ms_per_step": 1e3 * raw_s / args.steps,
        "env_ms_per_step": 1e3 * env_s / args.steps,
        "build_and_warmup_s": build_s,
        "env_step_graph": env.step_graph_active,
        "capture_failure": env.capture_failure,
        "commit": args.commit or checkout_commit(),
        "physics": physics,
        "physics_threads": (env.sim.host_physics.threads if env.sim.host_physics is not None
                            else None),
    }
    result["env_over_raw"] = result["env_steps_per_s"] / result["raw_physics_steps_per_s"]

    if args.profile and ranks.is_main:
        result["profile"] = profile_steps(env_step, args.profile_steps, device, args.profile,
                                          f"{args.task}, {n} worlds, {card}, "
                                          f"{'graph' if env.step_graph_active else 'eager'}")

    if args.ppo_iterations > 0:
        from contactmimic.rl.runner import ContactMimicRunner

        cfg = spec.runner_cfg()
        runner = ContactMimicRunner(env, cfg.to_rsl_rl(), log_dir=None, device=device)
        runner.learn(1)  # warm-up (allocations, autotuning)
        sync(device)
        start_together(ranks)
        t0 = time.perf_counter()
        runner.learn(args.ppo_iterations)
        sync(device)
        result["ppo_iteration_s"] = slowest(time.perf_counter() - t0, ranks) / args.ppo_iterations
        result["ppo_steps_per_env"] = cfg.num_steps_per_env
        result["ppo_samples_per_s"] = n * cfg.num_steps_per_env / result["ppo_iteration_s"]

    env.close()
    return result


def _append_row(path: str, result: dict[str, Any]) -> None:
    """A row of the env step table of docs/benchmarks.md."""
    ppo = f"{result['ppo_iteration_s']:.3f}" if "ppo_iteration_s" in result else "-"
    mode = "graph" if result["env_step_graph"] else "eager"
    engine = result["physics"] + (f", {result['physics_threads']} threads"
                                  if result["physics_threads"] else "")
    row = (
        f"| {result['date']} | {result['commit']} | {result['device']} | {result['task']} "
        f"({mode}; physics {engine}) | {result['num_envs']} | "
        f"{result['raw_physics_steps_per_s']:,.0f} ({result['raw_ms_per_step']:.2f} ms) | "
        f"{result['env_steps_per_s']:,.0f} ({result['env_ms_per_step']:.2f} ms) | "
        f"{100 * result['env_over_raw']:.0f}% | {ppo} |\n"
    )
    with open(path, "a") as f:
        f.write(row)


def profile_steps(step: Callable[[], None], steps: int, device: str, path: str,
                  title: str) -> dict[str, float]:
    """Profile ``steps`` calls of ``step``: the ops and kernels by device time (CPU time on
    the CPU) and the kernel launches per step, written to ``path``; returns the counts."""
    from torch.profiler import ProfilerActivity, profile

    cuda = device.startswith("cuda")
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
    sync(device)
    with profile(activities=activities) as prof:
        for _ in range(steps):
            step()
        sync(device)
    events = prof.key_averages()
    cuda_type = torch.autograd.DeviceType.CUDA
    kernels = [e for e in prof.events() if cuda and e.device_type == cuda_type]
    device_us = sum(k.device_time_total for k in kernels)
    counts = {"steps": float(steps), "kernel_launches_per_step": len(kernels) / steps,
              "device_ms_per_step": device_us / 1e3 / steps}
    sort = "cuda_time_total" if cuda else "cpu_time_total"
    table = events.table(sort_by=sort, row_limit=30)
    Path(path).write_text(f"# {title}\n{json.dumps(counts)}\n\n{table}\n")
    return counts


def _append_multi_gpu_row(path: str, r: dict) -> None:
    """A row of the Multi-GPU table of docs/benchmarks.md."""
    ppo_it = f"{r['ppo_iteration_s']:.3f}" if "ppo_iteration_s" in r else "-"
    ppo_sps = f"{r['ppo_samples_per_s']:,.0f}" if "ppo_samples_per_s" in r else "-"
    row = (f"| {r['date']} | {r['commit']} | {r['device']} | {r['task']} | "
           f"{r['num_envs_per_rank']} | {r['env_steps_per_s']:,.0f} | {ppo_it} | {ppo_sps} |\n")
    with open(path, "a") as f:
        f.write(row)


if __name__ == "__main__":
    main()
