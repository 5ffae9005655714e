"""cm-train: train a registered task with rsl-rl's OnPolicyRunner."""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from contactmimic.cli.args import check_physics_option
from contactmimic.cli.common import (
    check_device,
    default_warp_cache,
    init_warp,
    quiet_stdout,
    run_cli,
    to_jsonable,
    write_json,
)
from contactmimic.cli.train_args import build_parser
from contactmimic.errors import CheckpointError, ContactMimicError
from contactmimic.rl.distributed import DistContext, check_launch, setup_distributed
from contactmimic.rl.run_pieces import begin_iterations, end_piece, start_piece

if TYPE_CHECKING:  # the types only: torch, warp and MuJoCo load after the arguments' checks
    from contactmimic.envs.env_cfg import EnvCfg
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.registry import TaskSpec
    from contactmimic.rl.on_off_check import OnOffCheckCfg
    from contactmimic.rl.runner import ContactMimicRunner
    from contactmimic.rl.runner_cfg import RunnerCfg


@dataclass
class _Run:
    """One cm-train call: the task, its options, the resumed run's record and the on/off
    check's settings (all checked before torch and warp load), then where it runs."""

    spec: TaskSpec
    options: dict[str, Any]
    resumed: dict | None
    check_cfg: OnOffCheckCfg | None
    ranks: DistContext = field(default_factory=DistContext)
    physics: str = ""
    num_envs: int = 0
    run_dir: Path = Path()
    record: dict[str, Any] = field(default_factory=dict)


def main() -> int:
    parser = build_parser()
    args = parser.parse_args()
    check_physics_option(parser, args)
    args.distributed = args.distributed or args.nproc_per_node is not None
    check_launch(args.distributed, args.device, args.nproc_per_node, sys.argv[1:])
    # Every argument is checked, and the tasks listed, before torch, warp and MuJoCo load.
    from contactmimic.registry import list_tasks

    if args.list:
        for spec in list_tasks():
            print(f"{spec.name:<40} {spec.description}")
        return 0
    run = _checked_run(args)
    default_warp_cache()
    from contactmimic.sim.physics_choice import check_physics

    run.ranks = setup_distributed(args.distributed, args.device)
    run.physics = check_physics(args.physics, run.ranks.device)
    init_warp(run.ranks.device)
    env_cfg, runner_cfg = _configs(args, run)
    run.num_envs = env_cfg.num_envs
    run.run_dir = _run_dir(args, run.resumed is not None, runner_cfg.experiment_name)
    run.record = _run_record(args, run, env_cfg, runner_cfg)
    if run.ranks.is_main:
        run.run_dir.mkdir(parents=True, exist_ok=True)
        write_json(run.run_dir / "run.json", run.record)
        write_json(run.run_dir / "env_cfg.json", to_jsonable(env_cfg))
        write_json(run.run_dir / "agent_cfg.json", to_jsonable(runner_cfg))
    env, runner = _build(args, run, env_cfg, runner_cfg)
    start = runner.current_learning_iteration
    remaining = runner_cfg.max_iterations - start
    if remaining <= 0:
        run.record["pieces"].pop()  # this call trains nothing: no piece
        if run.ranks.is_main:
            write_json(run.run_dir / "run.json", run.record)
        print(f"nothing to do: the run already has {start} of {runner_cfg.max_iterations} "
              "iterations (raise --max-iterations)")
        return 0
    begin_iterations(run.record["pieces"], start)
    if run.ranks.is_main:
        write_json(run.run_dir / "run.json", run.record)
    t0 = time.monotonic()
    with stop_on_signals(runner):
        runner.learn(num_learning_iterations=remaining, init_at_random_ep_len=True)
    run.record.update(env.command_manager.run_record(run.resumed or {}))
    run.record.update(env.event_manager.run_record())
    piece_s = time.monotonic() - t0
    run.record["wall_time_s"] = round(piece_s, 1) + float(
        (run.resumed or {}).get("wall_time_s", 0.0))
    return _finish(run, runner, piece_s)


def _checked_run(args: argparse.Namespace) -> _Run:
    """The task, its options, the resumed run and the on/off check, each checked (one error
    line) before the heavy imports."""
    from contactmimic.registry import get_task

    check_device(args.device)
    resumed = _resumed_run(args)
    spec = get_task(args.task or "Track-Stand-Squat")  # fail fast, before heavy imports
    options = task_options(args, resumed)
    spec.check_options(options)
    if spec.options:
        spec.env_cfg(**options)  # a bad clip is one error line before torch and warp start
    return _Run(spec, options, resumed, on_off_check_cfg(args, spec, options, resumed))


def _configs(args: argparse.Namespace, run: _Run) -> tuple[EnvCfg, RunnerCfg]:
    """The task's env and runner configs with the command line's settings."""
    env_cfg = run.spec.env_cfg(**run.options)
    env_cfg.seed = args.seed + run.ranks.rank
    env_cfg.num_envs = args.num_envs or env_cfg.worlds_on(run.ranks.device)
    if args.step_graph is not None:
        env_cfg.capture_step_graph = args.step_graph
    if args.contacts_per_world:
        env_cfg.sim.contacts_per_world = args.contacts_per_world
    if args.constraints_per_world:
        env_cfg.sim.constraints_per_world = args.constraints_per_world
    env_cfg.sim.physics, env_cfg.sim.threads = run.physics, args.threads
    runner_cfg = run.spec.runner_cfg()
    if args.max_iterations is not None:
        runner_cfg.max_iterations = args.max_iterations
    if args.save_interval is not None:
        runner_cfg.save_interval = args.save_interval
    env_cfg.log_interval_steps = runner_cfg.num_steps_per_env
    return env_cfg, runner_cfg


def _run_dir(args: argparse.Namespace, resumed: bool, experiment: str) -> Path:
    """The resumed run's folder, or a new one: ``log_dir/experiment/stamp[_run_name]``."""
    if resumed:
        return Path(args.resume).parent
    stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
    return Path(args.log_dir) / experiment / (stamp + (f"_{args.run_name}" if args.run_name
                                                       else ""))


def _run_record(args: argparse.Namespace, run: _Run, env_cfg: EnvCfg,
                runner_cfg: RunnerCfg) -> dict[str, Any]:
    """What ``run.json`` keeps of the run before training (play, eval and --resume read
    it); a resumed run's earlier checks and pieces go on (``rl/run_pieces.py``)."""
    import torch

    device, resumed, check_cfg = run.ranks.device, run.resumed, run.check_cfg
    record = {
        "task": run.spec.name,
        "commit": None,  # this piece's (start_piece)
        "card": torch.cuda.get_device_name(device) if device.startswith("cuda") else "cpu",
        "num_envs": run.num_envs,
        "device": device,
        "seed": args.seed,
        "max_iterations": runner_cfg.max_iterations,
        "resume": args.resume,
        "contacts_per_world": args.contacts_per_world,
        "constraints_per_world": args.constraints_per_world,
        "step_graph": env_cfg.capture_step_graph,
        "physics": run.physics,
        **({"task_options": run.options} if run.options else {}),
        **({"distributed": run.ranks.record()} if args.distributed else {}),
        **({"on_off_check": check_cfg.record()} if check_cfg is not None else {}),
    }
    earlier_checks = list((resumed or {}).get("on_off_checks") or [])
    if earlier_checks or check_cfg is not None:
        record["on_off_checks"] = earlier_checks
    record["pieces"] = start_piece(record, resumed, str(run.run_dir), run.ranks.world_size)
    return record


def _build(args: argparse.Namespace, run: _Run, env_cfg: EnvCfg, runner_cfg: RunnerCfg
           ) -> tuple[ManagerBasedRLEnv, ContactMimicRunner]:
    """The env and the runner (seeded per rank), with the on/off check and the resumed
    state; rank 0 writes rsl-rl's config beside the run's."""
    import torch

    from contactmimic.rl.runner import ContactMimicRunner

    ranks, device, run_dir = run.ranks, run.ranks.device, run.run_dir
    torch.manual_seed(args.seed + ranks.rank)
    print(f"task {run.spec.name} | {run.num_envs} worlds on {device} | physics {run.physics}"
          + (f" | rank {ranks.rank} of {ranks.world_size}" if args.distributed else "")
          + (f" | run folder {run_dir}" if ranks.is_main else ""), flush=True)
    env = run.spec.make_env(env_cfg, device=device)
    train_cfg = runner_cfg.to_rsl_rl(run_name=args.run_name)
    train_cfg["seed"] = args.seed
    with quiet_stdout(not args.verbose):
        runner = ContactMimicRunner(env, train_cfg, device=device, verbose=args.verbose,
                                    log_dir=str(run_dir) if ranks.is_main else None)
    runner.task_name = run.spec.name
    if run.check_cfg is not None and ranks.is_main:
        runner.iteration_end = on_off_check(run.check_cfg, run.spec, run.record, runner,
                                            device, run_dir / "run.json")
    if args.resume:
        runner.load(str(args.resume), map_location=device)
        print(f"resumed from {args.resume}: iterations {runner.current_learning_iteration} "
              f"to {runner_cfg.max_iterations}")
    if ranks.is_main:
        (run_dir / "rsl_rl_cfg.json").write_text(json.dumps(to_jsonable(train_cfg), indent=2))
    return env, runner


def _finish(run: _Run, runner: ContactMimicRunner, piece_s: float) -> int:
    """``run.json`` at the end of the piece (``piece_s`` seconds of training) and the exit
    code: 0 when it ran to the end, 128 + the signal's number when a signal stopped it."""
    from contactmimic.rl.runner import RESUME_FILE

    record, run_dir, is_main = run.record, run.run_dir, run.ranks.is_main
    done = (runner.current_learning_iteration + 1
            if runner.stop_reason is None or runner.stopped_checkpoint is not None else None)
    end_piece(record["pieces"], done, piece_s, runner.stop_reason)
    if runner.stop_reason is None:
        record["iterations"] = runner.current_learning_iteration + 1
        if is_main:
            write_json(run_dir / "run.json", record)
            print(f"done: checkpoints and tensorboard events in {run_dir}")
        return 0
    record["interrupted"] = runner.stop_reason
    if is_main and runner.stopped_checkpoint is None:  # no iteration finished
        write_json(run_dir / "run.json", record)
        print(f"{runner.stop_reason}: stopped before the first iteration finished; nothing new "
              f"to save in {run_dir}", flush=True)
    elif is_main:
        record["iterations"] = runner.current_learning_iteration + 1
        write_json(run_dir / "run.json", record)
        print(f"{runner.stop_reason}: saved {runner.stopped_checkpoint} (continue with "
              f"cm-train --resume {run_dir / RESUME_FILE})", flush=True)
    return 128 + int(getattr(signal, runner.stop_reason, 0))


# Any: the registry's spec
def on_off_check_cfg(args: argparse.Namespace, spec: Any, options: dict[str, Any],
                     resumed: dict | None) -> Any:
    """The on/off check's settings from the command line (a resumed run's where left
    out), None when it is off; a task without the contact command is one error line."""
    from contactmimic.rl.on_off_check import OnOffCheckCfg, require_contact_task

    earlier = dict((resumed or {}).get("on_off_check") or {})
    interval = args.eval_interval if args.eval_interval is not None else earlier.get("interval")
    if not interval:
        if args.eval_worlds is not None or args.eval_steps is not None:
            raise ContactMimicError("--eval-worlds and --eval-steps size the on/off check; "
                                    "add --eval-interval N to run it")
        return None
    require_contact_task(spec.env_cfg(**options), spec.name)
    worlds = args.eval_worlds or earlier.get("worlds_per_set") or 16
    steps = args.eval_steps or earlier.get("max_steps")
    return OnOffCheckCfg(interval=int(interval), worlds_per_set=int(worlds),
                         max_steps=int(steps) if steps else None, seed=args.seed)


# Any: the run's config pieces
def on_off_check(cfg: Any, spec: Any, record: dict[str, Any], runner: Any, device: str,
                 run_json: Path) -> Any:
    """The check of this run, in its own env, writing ``run.json`` after each check."""
    from contactmimic.rl.on_off_check import OnOffCheck, build_check_env, check_key_joint

    env = build_check_env(spec, record, cfg, device)

    def write(entries: list[dict[str, Any]]) -> None:
        record["on_off_checks"] = entries
        write_json(run_json, record)

    return OnOffCheck(cfg, env, runner, check_key_joint(spec, env),
                      entries=record.get("on_off_checks"), on_entry=write)


@contextlib.contextmanager
def stop_on_signals(runner: Any) -> Iterator[None]:  # Any: rsl-rl's runner
    """While training: the first SIGINT (Ctrl-C) or SIGTERM asks the runner to stop at its
    next safe point and save; a second one aborts at once."""

    def handler(signum: int, frame: Any) -> None:  # Any: signal's frame
        name = signal.Signals(signum).name
        if runner.stop_reason is not None:
            raise KeyboardInterrupt
        runner.request_stop(name)
        print(f"{name}: stopping and saving a checkpoint ({name} again aborts without saving)",
              file=sys.stderr, flush=True)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def task_options(args: argparse.Namespace, resumed: dict | None) -> dict[str, Any]:
    """The task's options from the command line (a resumed run's where left out); the clip
    path is made absolute, so play and eval find it from any folder."""
    options = dict((resumed or {}).get("task_options") or {})
    for key in ("clip", "target", "mode", "clips", "mix_contact_groups", "mix_contact_prob"):
        value = getattr(args, key, None)
        if value is not None:
            options[key] = value
    from contactmimic.motion.clip import resolve_clip_path

    def absolute(clip: str) -> str:
        path = resolve_clip_path(clip)
        return str(path.resolve()) if path.exists() else clip

    if options.get("clip"):
        options["clip"] = absolute(options["clip"])
    if options.get("clips"):
        options["clips"] = [absolute(c) for c in options["clips"]]
    return options


def _resumed_run(args: argparse.Namespace) -> dict | None:
    """With --resume: the run's recorded settings, applied to ``args`` where the command
    line left them unset; a different --task is refused."""
    if not args.resume:
        return None
    from contactmimic.rl.policy_loader import read_run

    ckpt = Path(args.resume)
    if ckpt.is_dir():  # a run folder: continue from its resume.pt
        if not (ckpt / "resume.pt").is_file():
            raise CheckpointError(
                f"--resume {ckpt}: the folder has no resume.pt; pass a run folder cm-train "
                "wrote, or one of its model_N.pt files")
        ckpt = ckpt / "resume.pt"
        args.resume = str(ckpt)
    run = read_run(ckpt, flag="--resume")
    if args.task is not None and args.task != run["task"]:
        raise CheckpointError(
            f"--resume {ckpt} is a {run['task']} run but --task is {args.task}; leave --task "
            "out to continue it, or start a new run without --resume")
    args.task = run["task"]
    if args.num_envs is None:
        args.num_envs = run.get("num_envs")
    if args.contacts_per_world is None:
        args.contacts_per_world = run.get("contacts_per_world")
    if args.constraints_per_world is None:
        args.constraints_per_world = run.get("constraints_per_world")
    if args.max_iterations is None:
        args.max_iterations = run.get("max_iterations")
    return run


def entry() -> int:
    return run_cli(main)


if __name__ == "__main__":
    raise SystemExit(entry())
