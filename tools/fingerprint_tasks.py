"""Fingerprint every task's env: hashes of the observations, rewards, resets and episode
starts over a fixed seed, so a refactor can show it changed nothing.

    python tools/fingerprint_tasks.py --out /tmp/before.json          # before the change
    python tools/fingerprint_tasks.py --compare /tmp/before.json      # after: lists what differs

Each task is built on the CPU (``--num-envs`` worlds, seed 0), reset, and stepped
``--steps`` times with seeded random actions (``--action-std``, large enough that some
worlds fail and reset); per step the tool hashes the bytes of every observation group, the
rewards, the terminations and time-outs and the robot's joint state (the episode starts a
reset writes). The digests are only comparable on the same machine and software (float
results may differ elsewhere in their last bits), and with the same physics: the tool steps
mujoco-warp (``--physics``, default ``mujoco-warp``, whatever the CPU's default engine is, so
earlier fingerprints stay comparable) and records the engine in the JSON (``_meta``; files
without it were mujoco-warp's).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import torch

from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import default_warp_cache
from contactmimic.registry import get_task, list_tasks
from contactmimic.sim.physics_choice import PHYSICS_ENGINES

META = "_meta"
"""The JSON key of what was fingerprinted (the physics), beside the tasks."""
OPTIONS = {
    "clip": "data/humoto_clips/sit_on_table.npz",
    "clips": ["data/humoto_clips/sit_and_squat.npz", "data/humoto_clips/sit_on_table.npz"],
}
"""The options of the tasks that take them (Contact-Clip: a shipped clip; Contact-Multi:
two shipped clips of different objects)."""


def _digest(h: hashlib._Hash, t: torch.Tensor) -> None:
    h.update(t.detach().to("cpu").contiguous().numpy().tobytes())


def fingerprint(task: str, num_envs: int, steps: int, action_std: float,
                physics: str = "mujoco-warp") -> dict[str, str]:
    """Per stream (obs/<group>, reward, terminated, time_out, joint_state) a sha256 over
    all steps."""
    spec = get_task(task)
    options = {k: v for k, v in OPTIONS.items() if k in spec.options}
    torch.manual_seed(0)
    cfg = spec.env_cfg(**options)
    cfg.sim.physics = physics
    env = spec.make_env(cfg, num_envs=num_envs, device="cpu")
    try:
        gen = torch.Generator().manual_seed(1)
        streams: dict[str, hashlib._Hash] = {}

        def add(name: str, t: torch.Tensor) -> None:
            _digest(streams.setdefault(name, hashlib.sha256()), t)

        obs = env.reset()
        for name in sorted(obs.keys()):
            add(f"obs/{name}", obs[name])
        add("joint_state", env.robot.joint_pos)
        for _ in range(steps):
            act = torch.randn(num_envs, env.num_actions, generator=gen) * action_std
            obs, rew, dones, extras = env.step(act)
            for name in sorted(obs.keys()):
                add(f"obs/{name}", obs[name])
            add("reward", rew)
            add("done", dones)
            add("time_out", extras["time_outs"])
            add("joint_state", env.robot.joint_pos)
            add("root_state", env.robot.root_pos_w)
        return {k: h.hexdigest()[:16] for k, h in streams.items()}
    finally:
        env.close()


def main() -> None:
    p = Parser(description=summary(__doc__))
    p.add_argument("--tasks", nargs="*", default=None, help="task ids (default: every task)")
    p.add_argument("--num-envs", type=count(), default=4)
    p.add_argument("--steps", type=count(), default=40)
    p.add_argument("--action-std", type=float, default=1.0)
    p.add_argument("--out", default=None, help="write the fingerprints as JSON here")
    p.add_argument("--compare", default=None, help="JSON of an earlier run to compare with")
    p.add_argument("--physics", choices=PHYSICS_ENGINES, default="mujoco-warp",
                   help="the engine to fingerprint (default: mujoco-warp, as every earlier "
                   "fingerprint)")
    args = p.parse_args()
    default_warp_cache()
    import warp as wp

    wp.config.quiet = True
    names = args.tasks or [t.name for t in list_tasks()]
    before = json.loads(Path(args.compare).read_text()) if args.compare else None
    print(f"physics {args.physics}")
    if before is not None:
        theirs = before.get(META, {}).get("physics", "mujoco-warp")
        if theirs != args.physics:
            sys.exit(f"error: {args.compare} fingerprints physics {theirs}, this run "
                     f"{args.physics}; pass --physics {theirs}")
    result: dict[str, dict[str, str]] = {META: {"physics": args.physics}}
    differ = 0
    for name in names:
        result[name] = fp = fingerprint(name, args.num_envs, args.steps, args.action_std,
                                        args.physics)
        if before is None:
            print(f"{name}: {len(fp)} streams")
            continue
        old = before.get(name)
        if old is None:
            print(f"{name}: new (not in {args.compare})")
            continue
        changed = sorted(k for k in fp.keys() | old.keys() if fp.get(k) != old.get(k))
        differ += bool(changed)
        print(f"{name}: {'identical' if not changed else 'differs in ' + ', '.join(changed)}")
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    if differ:
        sys.exit(f"{differ} task(s) differ from {args.compare}")


if __name__ == "__main__":
    main()
