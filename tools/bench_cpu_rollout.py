"""The CPU engine against ``mujoco.rollout`` on the same scene and states: a task's env on
MuJoCo's C physics is stepped a while, then ``mujoco.rollout`` steps copies of its worlds
(their own models and states, the same controls held) for as many control steps, on as many
threads, beside the env's raw physics step and its full env step.

    python tools/bench_cpu_rollout.py --task Sit-And-Squat --num-envs 64 --threads 2
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
import torch
from mujoco import rollout

from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import cpu_torch_threads, default_warp_cache
from contactmimic.registry import get_task


def main() -> None:
    p = Parser(description=summary(__doc__))
    p.add_argument("--task", default="Sit-And-Squat")
    p.add_argument("--num-envs", type=count(), default=64)
    p.add_argument("--threads", type=count(), default=2)
    p.add_argument("--steps", type=count(), default=50)
    p.add_argument("--repeats", type=count(), default=3)
    args = p.parse_args()
    default_warp_cache()
    cpu_torch_threads("cpu")
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

    torch.manual_seed(0)
    cfg = get_task(args.task).env_cfg()
    cfg.sim.physics, cfg.sim.threads = "mujoco", args.threads
    env = ManagerBasedRLEnv(cfg, num_envs=args.num_envs, device="cpu")
    actions = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(20):
        env.step(actions)
    physics = env.sim.host_physics
    assert physics is not None
    m, n = env.sim.mj_model, env.num_envs
    substeps = env.cfg.sim.decimation
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros((n, mujoco.mj_stateSize(m, spec)))
    for i, (model, data) in enumerate(zip(physics.models, physics.datas, strict=True)):
        mujoco.mj_getState(model, data, state[i], spec)
    ctrl = np.stack([d.ctrl.copy() for d in physics.datas])[:, None, :]
    ctrl = np.repeat(ctrl, substeps * args.steps, axis=1)
    datas = [mujoco.MjData(m) for _ in range(args.threads)]
    rows = []
    with rollout.Rollout(nthread=args.threads) as r:
        r.rollout(physics.models, datas, state, ctrl[:, :substeps])  # warm-up
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            r.rollout(physics.models, datas, state, ctrl)
            ref = (time.perf_counter() - t0) / args.steps
            t0 = time.perf_counter()
            for _ in range(args.steps):
                env.sim.step()
            raw = (time.perf_counter() - t0) / args.steps
            t0 = time.perf_counter()
            for _ in range(args.steps):
                env.step(actions)
            full = (time.perf_counter() - t0) / args.steps
            rows.append((ref, raw, full))
    env.close()
    print(f"{args.task}, {n} worlds, {args.threads} threads, {substeps} substeps per control step")
    print("| mujoco.rollout ms (control steps/s) | raw physics ms (control steps/s) | "
          "env step ms | raw / rollout time | env / raw |")
    print("|---|---|---|---|---|")
    for ref, raw, full in rows:
        print(f"| {ref * 1e3:.1f} ({n / ref:,.0f}) | {raw * 1e3:.1f} ({n / raw:,.0f}) | "
              f"{full * 1e3:.1f} | {raw / ref:.2f}x | {raw / full:.0%} |")


if __name__ == "__main__":
    main()
