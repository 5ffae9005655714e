"""Where the env step spends its time: torch profiler over a few steps (dev tool).

    python tools/profile_env.py --num-envs 4096 --device cuda --steps 10
    python tools/profile_env.py --task Sit-And-Squat --num-envs 4 --device cpu --count-ops
    python tools/profile_env.py --task Sit-And-Squat --num-envs 4 --device cpu --count-ops \
        --physics mujoco-warp --by-term    # the ops per manager term and step section
"""

from __future__ import annotations

import collections
import time
import traceback
from collections.abc import Callable

import torch
from torch.profiler import ProfilerActivity, profile
from torch.utils._python_dispatch import TorchDispatchMode

from contactmimic.cli.args import Parser, count
from contactmimic.cli.common import default_warp_cache
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task
from contactmimic.sim.physics_choice import PHYSICS_ENGINES

# Ops that only make views (no kernel launch on a GPU).
VIEW_OPS = {
    "aten.view", "aten.unsqueeze", "aten.select", "aten.slice", "aten.expand",
    "aten._unsafe_view", "aten.squeeze", "aten.as_strided", "aten.reshape", "aten.alias",
    "aten.t", "aten.transpose", "aten.unbind", "aten.split", "aten.permute", "aten.detach",
    "aten.narrow", "aten.split_with_sizes", "aten._reshape_alias", "aten.lift_fresh",
    "aten.empty", "aten.empty_like",
}


def count_ops(env: ManagerBasedRLEnv, act: torch.Tensor, rows: int) -> None:
    """Count the ops one ``env.step`` dispatches, and where the non-view ones come from."""
    ops: collections.Counter[str] = collections.Counter()
    lines: collections.Counter[str] = collections.Counter()

    class Counting(TorchDispatchMode):
        def __torch_dispatch__(self, func: torch._ops.OpOverload, types: tuple[type, ...],
                               args: tuple[object, ...] = (),
                               kwargs: dict[str, object] | None = None) -> object:
            name = str(func.overloadpacket)
            ops[name] += 1
            if name not in VIEW_OPS:
                frames = [f for f in traceback.extract_stack() if "contactmimic" in f.filename]
                if frames:
                    f = frames[-1]
                    lines[f"{f.filename.split('src/')[-1]}:{f.lineno}  {f.line}"] += 1
            return func(*args, **(kwargs or {}))

    with Counting():
        env.step(act)
    kernels = sum(v for k, v in ops.items() if k not in VIEW_OPS)
    print(f"torch ops per env step: {sum(ops.values())} ({kernels} not views)")
    for line, n in lines.most_common(rows):
        print(f"{n:5d}  {line}")


class _Labelled:
    """A term or a step section whose ops count under ``label`` (``--by-term``)."""

    def __init__(self, fn: Callable[..., object], label: str, stack: list[str]) -> None:
        self.fn, self.label, self.stack = fn, label, stack

    def __call__(self, *args: object, **kwargs: object) -> object:
        self.stack.append(self.label)
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.stack.pop()

    def __getattr__(self, name: str) -> object:  # a class term's reset
        return getattr(self.fn, name)


def count_ops_by_term(env: ManagerBasedRLEnv, act: torch.Tensor) -> None:
    """The ops (kernels) of one ``env.step`` per term and step section."""
    stack = ["step (other)"]
    ops: collections.Counter[str] = collections.Counter()
    kernels: collections.Counter[str] = collections.Counter()
    terms = [("reward", t) for t in env.reward_manager.terms]
    terms += [("termination", t) for t in env.termination_manager.terms]
    terms += [("observation", t) for g in env.observation_manager.terms.values() for t in g]
    for kind, term in terms:
        term.impl = _Labelled(term.impl, f"{kind} {term.name}", stack)
    sections = {"actions": (env.action_manager, ("process", "apply")),
                "physics": (env.sim, ("physics_step",)),
                "reset": (env, ("_reset",)),
                "observations (manager)": (env, ("_write_observations",)),
                "terminations (manager)": (env.termination_manager, ("compute",)),
                "rewards (manager)": (env.reward_manager, ("compute",))}
    for name, cmd in env.command_manager.terms.items():
        sections[f"command {name}.refresh_state"] = (cmd, ("refresh_state",))
        sections[f"command {name}.reset"] = (cmd, ("reset",))
        sections[f"command {name}.post_reset"] = (cmd, ("post_reset",))
        sections[f"command {name}.compute"] = (cmd, ("compute",))
    for label, (obj, methods) in sections.items():
        for m in methods:
            setattr(obj, m, _Labelled(getattr(obj, m), label, stack))

    class Counting(TorchDispatchMode):
        def __torch_dispatch__(self, func: torch._ops.OpOverload, types: tuple[type, ...],
                               args: tuple[object, ...] = (),
                               kwargs: dict[str, object] | None = None) -> object:
            ops[stack[-1]] += 1
            kernels[stack[-1]] += str(func.overloadpacket) not in VIEW_OPS
            return func(*args, **(kwargs or {}))

    with Counting():
        env.step(act)
    print(f"torch ops per env step: {sum(ops.values())} ({sum(kernels.values())} not views)")
    for label, n in kernels.most_common():
        print(f"{n:5d} ({ops[label]:5d} ops)  {label}")


def main() -> None:
    p = Parser()
    p.add_argument("--task", default="Track-Stand-Squat")
    p.add_argument("--num-envs", type=count(), default=64)
    p.add_argument("--device", default=None)
    p.add_argument("--steps", type=count(), default=10)
    p.add_argument("--rows", type=count(), default=30)
    p.add_argument(
        "--count-ops",
        action="store_true",
        help="count the torch ops of one env step (kernel-launching ones apart from views) "
        "and list the source lines that issue the most",
    )
    p.add_argument("--by-term", action="store_true",
                   help="with --count-ops: the kernels per term and step section instead")
    p.add_argument("--physics", choices=PHYSICS_ENGINES, default=None,
                   help="the physics engine (default: the device's); on a GPU the step runs "
                   "mujoco-warp, so --physics mujoco-warp counts the ops a GPU step launches")
    args = p.parse_args()
    default_warp_cache()  # warp reads it when it initialises, at the first kernel
    spec = get_task(args.task)
    cfg = spec.env_cfg()
    if args.physics is not None:
        cfg.sim.physics = args.physics
    env = spec.make_env(cfg, args.num_envs, args.device)
    act = torch.zeros(args.num_envs, env.num_actions, device=env.device)
    for _ in range(5):
        env.step(act)
    if args.count_ops:
        if args.by_term:
            count_ops_by_term(env, act)
        else:
            count_ops(env, act, args.rows)
        return
    cuda = env.device.startswith("cuda")
    acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
    sections = {
        "physics": env.sim.step,
        "commands": lambda: (
            env.command_manager.refresh_state(),
            env.command_manager.compute(env.step_dt),
        ),
        "terminations": env.termination_manager.compute,
        "rewards": lambda: env.reward_manager.compute(env.step_dt),
        "reset": lambda: env.reset_worlds(env.termination_manager.terminated),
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
