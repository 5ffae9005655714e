"""mjlab's G1 motion tracking beside ours: its env step, raw physics and PPO iteration on
the same card, world count and motion, as JSON with the fields of ``tools/bench_env.py``.

    python tools/bench_mjlab.py --num-envs 4096 --device cuda --json mjlab.json

mjlab is not a dependency of this project and pins other versions of the simulator stack
(mjlab 1.6.0: mujoco and mujoco-warp ~=3.11, rsl-rl-lib 5.4.2), so this script runs in
mjlab's own environment and imports nothing of contactmimic. The motion is Track-Stand-Squat's
clip (``data/humoto_clips/stand_squat.npz``): its arrays are the motion file mjlab's tracking
command reads (50 fps; joints and bodies in the order of mjlab's G1 model, which the script
checks), so both trackers follow the same reference. What each step computes:
mjlab's ``Mjlab-Tracking-Flat-Unitree-G1`` as it ships (flat floor, the robot only, 0.005 s
physics x 4 per control step, its own observations, rewards, pushes and randomisation);
ours: ``Track-Stand-Squat`` (the same physics rates and BeyondMimic's terms,
docs/benchmarks.md). Raw physics is mjlab's ``sim.step()`` called decimation times per
control step; the env step is ``env.step`` with random actions (std 0.3, as bench_env).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
TASK = "Mjlab-Tracking-Flat-Unitree-G1"
CLIP = REPO / "data" / "humoto_clips" / "stand_squat.npz"


def fail(message: str) -> None:
    print(f"bench_mjlab: {message}", file=sys.stderr)
    raise SystemExit(2)


def sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def timed(fn: Callable[[], object], steps: int, device: str) -> float:
    sync(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    sync(device)
    return time.perf_counter() - t0


def check_motion(clip: Path) -> None:
    """The clip's joints and bodies in the order of mjlab's G1 model (its motion loader
    indexes the arrays by that model's body ids)."""
    import mujoco
    from mjlab.asset_zoo.robots.unitree_g1 import g1_constants

    model = mujoco.MjModel.from_xml_path(str(g1_constants.G1_XML))
    data = np.load(clip)
    bodies = [model.body(i).name for i in range(1, model.nbody)]
    joints = [model.joint(i).name for i in range(1, model.njnt)]
    if list(data["body_names"]) != bodies or list(data["joint_names"]) != joints:
        fail(f"{clip}: its bodies or joints are not in the order of mjlab's G1 model; "
             "pass a clip of the 29-dof G1 made by tools/make_clips.py")
    if float(data["fps"]) != 50.0:
        fail(f"{clip}: {float(data['fps'])} fps; mjlab's tracking expects 50")


def bench(args: argparse.Namespace) -> dict[str, object]:
    import mjlab.tasks
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.rl import RslRlVecEnvWrapper
    from mjlab.tasks.registry import load_env_cfg, load_rl_cfg, load_runner_cls

    t_build = time.perf_counter()
    env_cfg = load_env_cfg(args.task)
    env_cfg.scene.num_envs = args.num_envs
    env_cfg.commands["motion"].motion_file = str(args.clip)
    env = ManagerBasedRlEnv(cfg=env_cfg, device=args.device)
    env.reset()
    actions = torch.zeros(env.num_envs, env.action_manager.total_action_dim, device=env.device)
    decimation = env.cfg.decimation

    def env_step() -> None:
        actions.normal_(0.0, 0.3)
        env.step(actions)

    def raw_step() -> None:
        for _ in range(decimation):
            env.sim.step()

    for _ in range(args.warmup):
        raw_step()
        env_step()
    sync(args.device)
    build_s = time.perf_counter() - t_build
    raw_s = timed(raw_step, args.steps, args.device)
    env_s = timed(env_step, args.steps, args.device)
    n = args.num_envs
    card = (torch.cuda.get_device_name(torch.device(args.device))
            if args.device.startswith("cuda") else "CPU")
    import mjlab
    import mujoco_warp

    result: dict[str, object] = {
        "date": datetime.date.today().isoformat(), "task": args.task, "device": card,
        "num_envs": n, "decimation": decimation, "steps": args.steps,
        "raw_physics_steps_per_s": n * args.steps / raw_s,
        "env_steps_per_s": n * args.steps / env_s,
        "raw_ms_per_step": 1e3 * raw_s / args.steps, "env_ms_per_step": 1e3 * env_s / args.steps,
        "env_over_raw": raw_s / env_s, "build_and_warmup_s": build_s,
        "mjlab": getattr(mjlab, "__version__", "1.6.0"),
        "mujoco_warp": getattr(mujoco_warp, "__version__", "?"), "motion": str(args.clip.name),
    }
    if args.ppo_iterations > 0:
        agent_cfg = load_rl_cfg(args.task)
        agent_cfg.logger = "tensorboard"
        runner_cls = load_runner_cls(args.task)
        if runner_cls is None:
            fail(f"{args.task} has no runner class in mjlab's registry")
        wrapped = RslRlVecEnvWrapper(env, clip_actions=agent_cfg.clip_actions)
        with tempfile.TemporaryDirectory() as log_dir:
            runner = runner_cls(wrapped, dataclasses.asdict(agent_cfg), log_dir, args.device,
                                registry_name=None)
            runner.learn(num_learning_iterations=1)  # warm-up
            sync(args.device)
            t0 = time.perf_counter()
            runner.learn(num_learning_iterations=args.ppo_iterations)
            sync(args.device)
            per_iteration = (time.perf_counter() - t0) / args.ppo_iterations
        result["ppo_iteration_s"] = per_iteration
        result["ppo_steps_per_env"] = agent_cfg.num_steps_per_env
        result["ppo_samples_per_s"] = n * agent_cfg.num_steps_per_env / per_iteration
    env.close()
    return result


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default=TASK, help=f"an mjlab tracking task (default {TASK})")
    p.add_argument("--clip", type=Path, default=CLIP, help="the motion (default: "
                   "Track-Stand-Squat's clip)")
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--device", default="cuda")
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--ppo-iterations", type=int, default=2)
    p.add_argument("--json", type=Path, default=None, help="write the result here")
    args = p.parse_args()
    try:
        import mjlab  # noqa: F401
    except ImportError:
        fail("mjlab is not installed in this environment: pip install mjlab==1.6.0 in an "
             "environment of its own (it pins mujoco ~=3.11 and rsl-rl-lib 5.4.2)")
    if not args.clip.is_file():
        fail(f"{args.clip}: no such clip; pass --clip a clip of data/humoto_clips/")
    check_motion(args.clip)
    result = bench(args)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")


if __name__ == "__main__":
    main()
