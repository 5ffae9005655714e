"""cm-play: replay a trained policy, optionally writing a video and an ONNX export, or
serving it live in the browser with per-body contact controls (--viewer)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from contactmimic.cli.args import PORT, Parser, add_physics_options, check_physics_option, count
from contactmimic.cli.common import check_device, default_warp_cache, init_warp, run_cli
from contactmimic.errors import CheckpointError
from contactmimic.managers.command_protocols import ContactReference, MotionSetCommand
from contactmimic.rl.shipped import check_motion, motions_help
from contactmimic.utils.gl_backend import choose_offscreen_gl
from contactmimic.utils.kernel_notice import kernels_ready
from contactmimic.utils.text import plural
from contactmimic.viewer.server import DEFAULT_HOST, DEFAULT_PORT

if TYPE_CHECKING:
    from tensordict import TensorDict

    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.rl.playback import ClipPlayback
    from contactmimic.rl.policy_loader import LoadedPolicy


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="cm-play", description=__doc__)
    p.add_argument("--checkpoint", default=None, help="model_N.pt inside a cm-train run folder")
    p.add_argument("--policy", default=None,
                   help="a shipped policy folder instead of --checkpoint (policies/<Task>, "
                   "written by tools/ship_policy.py RUN_DIR)")
    p.add_argument("--num-envs", type=count(), default=1)
    p.add_argument("--steps", type=count(), default=500, help="control steps to run")
    p.add_argument("--device", default=None, help="cuda, cuda:N or cpu (default: cuda if present)")
    p.add_argument("--video", default=None, help="write an MP4 of world 0 here")
    p.add_argument("--export-onnx", default=None, help="write the policy as ONNX here")
    p.add_argument("--contact", choices=("clip", "on", "off"), default="clip",
                   help="contact command on the same keypoints: follow the clip's labels, or "
                   "force the task's contact labels on / off (contact tasks)")
    p.add_argument("--contact-bodies", nargs="*", default=None,
                   help="bodies the --contact override applies to (default: the task's bodies)")
    p.add_argument("--keypoints", choices=("near", "far"), default="near",
                   help="contact tasks: follow the clip's keypoints or those of its far "
                   "(inflated-geometry) variant, whose task labels are off (default: near)")
    p.add_argument("--motion", default=None, metavar="NAME",
                   help="a policy of several motions: the motion to play (default: the "
                   f"first); {motions_help()}")
    p.add_argument("--remove-object", action="store_true",
                   help="contact tasks: the object out of reach, every label off")
    p.add_argument("--augment", action="store_true",
                   help="start episodes as training does (sampled frames, object removal, "
                   "far keypoints and label flips drawn per episode) instead of every "
                   "episode at the clip's first frame on the chosen keypoints")
    p.add_argument("--viewer", action="store_true",
                   help="serve a live web viewer of one world with contact controls instead "
                   "of a fixed number of steps")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help="viewer address (default: this machine only; 0.0.0.0 to reach it "
                   "from other machines)")
    p.add_argument("--port", type=PORT, default=DEFAULT_PORT, help="viewer port")
    add_physics_options(p)
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar while a --video is recorded (it shows only on a "
                   "terminal anyway)")
    p.add_argument(
        "--no-terminations",
        action="store_true",
        help="keep episodes running through failures (time-outs still reset)",
    )
    return p


def check_options(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse option combinations that cannot run, and what is wrong on this machine (the
    device, a taken viewer port), before anything slow is loaded."""
    check_physics_option(parser, args)
    if args.augment and (args.keypoints == "far" or args.remove_object):
        parser.error("--augment draws the keypoints and the object per episode; leave out "
                     "--keypoints far and --remove-object")
    if args.viewer and (args.augment or args.keypoints == "far" or args.remove_object):
        parser.error("the viewer chooses keypoints and object on its page; leave out "
                     "--keypoints, --remove-object and --augment with --viewer")
    check_device(args.device)
    if args.viewer:  # before the minutes of loading: a taken port is reported at once
        from contactmimic.viewer.server import check_port_free

        check_port_free(args.host, args.port)
    if args.video:  # MuJoCo picks its GL backend when it is first imported
        choose_offscreen_gl()


def load(args: argparse.Namespace) -> LoadedPolicy:
    """The policy of --checkpoint / --policy in its env, on the chosen device."""
    from contactmimic.rl.policy_loader import (
        PlaySettings,
        load_policy,
        policy_file,
        read_run,
        read_run_record,
    )

    ckpt = policy_file(args.checkpoint, args.policy)
    if args.motion is not None:  # a motion the policy does not have: before torch
        check_motion(read_run_record(ckpt), args.motion)
    read_run(ckpt)  # a wrong file is reported before warp and the env are set up
    from contactmimic.viewer.policy_session import VIEWER_SETTINGS

    default_warp_cache()
    import torch

    from contactmimic.sim.simulator import resolve_device

    device = resolve_device(args.device)
    init_warp(device)
    if args.viewer and device == "cpu":
        # One world: tensors of a few hundred numbers, where a second thread only waits
        # (and, with other programs on the cores, made the actor 30x slower).
        torch.set_num_threads(1)
    base = VIEWER_SETTINGS if args.viewer else PlaySettings(num_envs=args.num_envs)
    settings = dataclasses.replace(base, terminations=not args.no_terminations)
    from contactmimic.sim.physics_choice import check_physics

    settings = dataclasses.replace(settings, physics=check_physics(args.physics, device),
                                   threads=args.threads)
    loaded = load_policy(ckpt, device, settings)
    if args.motion is not None:  # checked against the task's motions above
        loaded.env.command_manager.find(MotionSetCommand).focus_motion(args.motion)
    return loaded


def start(args: argparse.Namespace, env: ManagerBasedRLEnv,
          task: str) -> tuple[TensorDict, ClipPlayback | None]:
    """The first observations and the clip playback (None with --augment), with the contact
    labels forced as --contact / --contact-bodies ask."""
    from contactmimic.rl.playback import ClipPlayback, PlayTrajectory

    playback = None if args.augment else ClipPlayback(
        env, PlayTrajectory(far=args.keypoints == "far", removed=args.remove_object), task)
    obs = env.reset() if playback is None else playback.start()
    if args.contact != "clip" or args.contact_bodies:
        command = env.command_manager.find_optional(ContactReference)
        if command is None:
            raise CheckpointError(f"--contact needs a contact task; {task} has no contact "
                                  "command")
        bodies = args.contact_bodies or command.clip.metadata.get("target_bodies")
        value = None if args.contact == "clip" else float(args.contact == "on")
        command.set_contact_override(value, bodies)
        obs = env.refresh_observations()  # the first action sees the forced label
    return obs, playback


def main() -> int:
    parser = build_parser()
    args = parser.parse_args()
    check_options(parser, args)
    loaded = load(args)
    spec, env, policy = loaded.spec, loaded.env, loaded.policy

    if args.export_onnx:
        from contactmimic.rl.export import export_onnx

        out = export_onnx(loaded.actor, env, spec.name, Path(args.export_onnx))
        print(f"wrote {out}")

    if args.viewer:
        from contactmimic.viewer.policy_session import PolicySession
        from contactmimic.viewer.server import serve_policy

        return serve_policy(PolicySession(env, policy), f"cm-play {spec.name}", args.host,
                            args.port)

    import torch

    obs, playback = start(args, env, spec.name)
    recorder = None
    if args.video:  # after the start: the camera is placed from the robot's first pose
        from contactmimic.cli.video import VideoRecorder, contact_markers, reference_markers

        recorder = VideoRecorder(env, Path(args.video))
    total = torch.zeros(args.num_envs, device=env.device)
    from contactmimic.utils.progress import progress_bar

    with torch.inference_mode(), progress_bar(args.steps, f"cm-play {spec.name}",
                                              quiet=args.quiet or recorder is None) as bar:
        for k in range(args.steps):
            actions = policy(obs)
            obs, rew, dones, _ = env.step(actions)
            if k == 0:
                kernels_ready()
            total += rew
            if playback is not None:
                obs = playback.after_step(obs, dones)
            if recorder is not None:
                recorder.capture(reference_markers(env) + contact_markers(env))
            bar.update(1)
    print(f"{plural(args.steps, 'step')}: mean return {total.mean().item():.3f}")
    if recorder is not None:
        path = recorder.save(fps=1.0 / env.step_dt)
        print(f"wrote {path} ({len(recorder.frames)} frames)")
    return 0


def entry() -> int:
    return run_cli(main)


if __name__ == "__main__":
    raise SystemExit(entry())
