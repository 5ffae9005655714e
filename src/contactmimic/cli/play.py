"""cm-play: replay a trained policy, optionally writing a video and an ONNX export, or
serving it live in the browser with per-body contact controls (--viewer)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from contactmimic.cli.common import (
    default_warp_cache,
    env_cfg_for_run,
    init_warp,
    quiet_stdout,
    run_cli,
)
from contactmimic.errors import CheckpointError
from contactmimic.viewer.server import DEFAULT_HOST, DEFAULT_PORT


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cm-play", description=__doc__)
    p.add_argument("--checkpoint", default=None, help="model_N.pt inside a cm-train run folder")
    p.add_argument("--policy", default=None,
                   help="a shipped policy folder (policies/<Task>) instead of --checkpoint")
    p.add_argument("--num-envs", type=int, default=1)
    p.add_argument("--steps", type=int, default=500, help="control steps to run")
    p.add_argument("--device", default=None, help="cuda, cuda:N or cpu (default: cuda if present)")
    p.add_argument("--video", default=None, help="write an MP4 of world 0 here")
    p.add_argument("--export-onnx", default=None, help="write the policy as ONNX here")
    p.add_argument("--contact", choices=("clip", "on", "off"), default="clip",
                   help="contact command on the same keypoints: follow the clip's labels, or "
                   "force the task's contact labels on / off (contact tasks)")
    p.add_argument("--contact-bodies", nargs="*", default=None,
                   help="bodies the --contact override applies to (default: the task's bodies)")
    p.add_argument("--viewer", action="store_true",
                   help="serve a live web viewer of one world with contact controls instead "
                   "of a fixed number of steps")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help="viewer address (default: this machine only; 0.0.0.0 to reach it "
                   "from other machines)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help="viewer port")
    p.add_argument("--physics", choices=("mujoco-warp", "mujoco"), default=None,
                   help="who runs the physics: mujoco-warp, or MuJoCo's C library for one "
                   "world on the CPU (default: mujoco for --viewer on the CPU, so it runs in "
                   "real time; mujoco-warp otherwise)")
    p.add_argument(
        "--no-terminations",
        action="store_true",
        help="keep episodes running through failures (time-outs still reset)",
    )
    return p


def read_run(checkpoint: Path) -> dict:
    if not checkpoint.is_file():
        raise CheckpointError(f"checkpoint {checkpoint} not found; pass a model_N.pt file")
    run_json = checkpoint.parent / "run.json"
    if not run_json.is_file():
        raise CheckpointError(
            f"{run_json} missing: --checkpoint must point into a cm-train run folder "
            "(or --policy to a shipped policy folder)"
        )
    run = json.loads(run_json.read_text())
    from contactmimic.registry import get_task
    from contactmimic.rl.runner import check_checkpoint_task

    get_task(run["task"])  # an unknown task first: it is what the user has to fix
    check_checkpoint_task(checkpoint, run["task"])  # truncated or foreign: before the env
    return run


def main() -> int:
    args = build_parser().parse_args()
    if args.viewer:  # before the minutes of loading: a taken port is reported at once
        from contactmimic.viewer.server import check_port_free

        check_port_free(args.host, args.port)
    if args.video:  # MuJoCo picks its GL backend when it is first imported
        os.environ.setdefault("MUJOCO_GL", "egl")
    from contactmimic.rl.runner import checkpoint_path

    ckpt = checkpoint_path(args.checkpoint, args.policy)
    run = read_run(ckpt)
    from contactmimic.registry import get_task

    spec = get_task(run["task"])
    default_warp_cache()
    import torch

    from contactmimic.rl.runner import ContactMimicRunner
    from contactmimic.sim.simulator import resolve_device

    device = resolve_device(args.device)
    init_warp(device)
    env_cfg = env_cfg_for_run(spec, run)
    if args.no_terminations:
        env_cfg.terminations = {k: v for k, v in env_cfg.terminations.items() if v.time_out}
    env_cfg.events = {k: v for k, v in env_cfg.events.items() if v.mode != "interval"}
    if args.viewer:
        # The viewer shows what the policy does with exactly the command the user sets:
        # no observation noise (it would also make a toggle's effect hard to compare).
        for group in env_cfg.observations.values():
            group.enable_corruption = False
    num_envs = 1 if args.viewer else args.num_envs
    env_cfg.sim.physics = args.physics or (
        "mujoco" if args.viewer and device == "cpu" else "mujoco-warp")
    env = spec.make_env(env_cfg, num_envs=num_envs, device=device)
    runner_cfg = spec.runner_cfg()
    with quiet_stdout():
        runner = ContactMimicRunner(env, runner_cfg.to_rsl_rl(), log_dir=None, device=device)
    runner.task_name = spec.name
    try:
        runner.load(str(ckpt), map_location=device)
    except CheckpointError as exc:
        raise CheckpointError(f"checkpoint {ckpt} does not fit task {spec.name}: {exc}") from exc
    policy = runner.get_inference_policy(device=device)

    if args.export_onnx:
        from contactmimic.rl.export import export_onnx

        out = export_onnx(runner.alg.get_policy(), env, spec.name, Path(args.export_onnx))
        print(f"wrote {out}")

    if args.viewer:
        from contactmimic.viewer.server import serve_policy

        return serve_policy(env, policy, f"cm-play {spec.name}", args.host, args.port)

    recorder = None
    if args.video:
        from contactmimic.cli.video import VideoRecorder, contact_markers, reference_markers

        recorder = VideoRecorder(env, Path(args.video))
    obs = env.reset()
    command = env.command_manager.get_term("motion")
    if args.contact != "clip" or args.contact_bodies:
        if not hasattr(command, "set_contact_override"):
            raise CheckpointError(f"--contact needs a contact task; {spec.name} has no contact "
                                  "command")
        bodies = args.contact_bodies or command.clip.metadata.get("target_bodies")
        value = None if args.contact == "clip" else float(args.contact == "on")
        command.set_contact_override(value, bodies)
        obs = env.get_observations()
    total = torch.zeros(args.num_envs, device=env.device)
    with torch.inference_mode():
        for _ in range(args.steps):
            actions = policy(obs)
            obs, rew, _, _ = env.step(actions)
            total += rew
            if recorder is not None:
                recorder.capture(reference_markers(env) + contact_markers(env))
    print(f"{args.steps} steps: mean return {total.mean().item():.3f}")
    if recorder is not None:
        path = recorder.save(fps=1.0 / env.step_dt)
        print(f"wrote {path} ({len(recorder.frames)} frames)")
    return 0


def entry() -> int:
    return run_cli(main)


if __name__ == "__main__":
    raise SystemExit(entry())
