"""Benchmark: the live viewer's loop (one world on the CPU) against the policy rate.

    python tools/bench_viewer.py --task Sit-And-Squat --append-md docs/benchmarks.md

Times what ``cm-play --viewer`` does per control step, without its real-time pacing: the
policy's action, ``env.step``, copying the world's state to the host and updating the
scene on a running viser server, for each physics engine (``SimCfg.physics``). The policy
is the task's actor as cm-train initialises it (a trained one costs the same). Warm-up
steps (kernel loading, first allocations) are excluded. Besides wall time it records the
process's CPU time per step (all its threads, viser's included), which is what the loop
costs when other programs share the cores, and the load average while it ran. Real time
is the env's policy rate (50 Hz); a factor of 1 or more means the viewer keeps up.
"""

from __future__ import annotations

import datetime
import json
import os
import socket
import time
from pathlib import Path

import torch

from contactmimic.bench.timing import device_name
from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import checkout_commit, default_warp_cache, quiet_stdout
from contactmimic.registry import get_task


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def time_viewer_loop(task: str, physics: str, steps: int, warmup: int) -> dict:
    from contactmimic.rl.policy_loader import env_cfg_for_run
    from contactmimic.rl.runner import ContactMimicRunner
    from contactmimic.viewer.policy_session import VIEWER_SETTINGS, PolicySession
    from contactmimic.viewer.scene import MujocoScene
    from contactmimic.viewer.server import open_server, stop_server

    spec = get_task(task)
    cfg = env_cfg_for_run(spec, {"task": task}, VIEWER_SETTINGS)  # as cm-play --viewer
    cfg.sim.physics = physics
    env = spec.make_env(cfg, num_envs=1, device="cpu")
    with quiet_stdout():
        runner = ContactMimicRunner(env, spec.runner_cfg().to_rsl_rl(), log_dir=None,
                                    device="cpu")
    session = PolicySession(env, runner.get_inference_policy(device="cpu"))
    with quiet_stdout():
        server = open_server("127.0.0.1", free_port(), "bench")
    try:
        scene = MujocoScene(server, env.mj_model, session.contact_bodies)

        def one_step() -> None:
            session.step()
            scene.update(session.state())

        for _ in range(warmup):
            one_step()
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            one_step()
        seconds, cpu_seconds = time.perf_counter() - t0, time.process_time() - c0
    finally:
        with quiet_stdout():
            stop_server(server)
        env.close()
    rate = steps / seconds
    return {"physics": physics, "steps_per_s": rate, "ms_per_step": 1e3 * seconds / steps,
            "cpu_ms_per_step": 1e3 * cpu_seconds / steps, "real_time_factor": rate * env.step_dt,
            "load_average_1min": os.getloadavg()[0]}


def main() -> None:
    p = Parser(description=summary(__doc__))
    p.add_argument("--task", default="Sit-And-Squat")
    p.add_argument("--physics", nargs="+", default=["mujoco", "mujoco-warp"],
                   choices=["mujoco", "mujoco-warp"])
    p.add_argument("--steps", type=count(), default=200)
    p.add_argument("--warmup", type=count(0), default=10)
    p.add_argument("--threads", type=count(), default=1,
                   help="torch CPU threads (cm-play --viewer uses 1 on the CPU)")
    p.add_argument("--append-md", default=None, help="append result rows to this Markdown file")
    p.add_argument("--json", default=None, help="write the results as JSON here")
    args = p.parse_args()
    default_warp_cache()
    if args.threads:
        torch.set_num_threads(args.threads)
    card = device_name("cpu")
    commit = checkout_commit()
    rows = []
    for physics in args.physics:
        # fewer steps for the slow engine: its rate is steady after a few
        steps = args.steps if physics == "mujoco" else max(10, args.steps // 10)
        r = time_viewer_loop(args.task, physics, steps, args.warmup)
        r.update(date=datetime.date.today().isoformat(), commit=commit, device=card,
                 task=args.task, steps=steps)
        rows.append(r)
        print(json.dumps(r), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    if args.append_md:
        with open(args.append_md, "a") as f:
            for r in rows:
                f.write(f"| {r['date']} | {r['commit']} | {r['device']} | {r['task']} | "
                        f"{r['physics']} | {r['steps_per_s']:.1f} ({r['ms_per_step']:.1f} ms) | "
                        f"{r['cpu_ms_per_step']:.1f} | {r['real_time_factor']:.2f} | "
                        f"{r['load_average_1min']:.1f} |\n")


if __name__ == "__main__":
    main()
