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
from pathlib import Path
from typing import Any

from contactmimic.cli.args import SEED, Parser, add_physics_options, check_physics_option, count
from contactmimic.cli.common import (
    check_device,
    checkout_commit,
    default_warp_cache,
    init_warp,
    quiet_stdout,
    run_cli,
    to_jsonable,
    write_json,
)
from contactmimic.errors import CheckpointError, ContactMimicError
from contactmimic.rl.distributed import check_launch, setup_distributed


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="cm-train", description=__doc__)
    p.add_argument("--task", default=None,
                   help="registered task id (default: Track-Stand-Squat, or the resumed run's)")
    p.add_argument("--list", action="store_true", help="print the registered tasks and exit")
    p.add_argument("--clip", default=None, metavar="CLIP.npz",
                   help="Contact-Clip tasks: the labelled clip with its object (e.g. from "
                   "tools/import_humoto.py)")
    p.add_argument("--target", default=None, metavar="BODY:PART,...",
                   help="Contact-Clip tasks: target contact pairs (default: the clip's)")
    p.add_argument("--mode", default=None, choices=("balanced", "tp_fp"),
                   help="Contact-Clip tasks: contact label reward mode (default: the clip's)")
    p.add_argument("--clips", nargs="+", default=None, metavar="CLIP.npz",
                   help="Contact-Multi: the labelled clips trained in one policy")
    p.add_argument("--mix-contact-groups", nargs="+", default=None, metavar="A:B",
                   help="Contact-Multi: motions whose contact labels are swapped per episode")
    p.add_argument("--mix-contact-prob", type=float, default=None, metavar="P",
                   help="Contact-Multi: probability of a swapped-label episode (default 0.3 "
                   "with --mix-contact-groups)")
    p.add_argument(
        "--num-envs",
        type=count(),
        default=None,
        help="parallel worlds (default: 4096 on cuda, 8 on cpu)",
    )
    p.add_argument(
        "--max-iterations",
        type=count(),
        default=None,
        help="PPO iterations (default: the task's; 30000)",
    )
    p.add_argument("--device", default=None, help="cuda, cuda:N or cpu (default: cuda if present)")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--log-dir", default="logs", help="root folder of the runs")
    p.add_argument("--run-name", default="", help="suffix of the run folder")
    p.add_argument("--resume", default=None, metavar="RUN_DIR|CHECKPOINT",
                   help="a run folder (its resume.pt) or a model_N.pt / resume.pt of a run to "
                   "continue (in its own folder, with its settings; --max-iterations is then "
                   "the run's total)")
    p.add_argument("--save-interval", type=count(), default=None, help="iterations between saves")
    p.add_argument(
        "--contacts-per-world",
        type=count(),
        default=None,
        help="contact buffer slots per world (default: sized from the scene)",
    )
    p.add_argument(
        "--constraints-per-world",
        type=count(),
        default=None,
        help="constraint rows per world (default: sized from the contacts and joint limits)",
    )
    graph = p.add_mutually_exclusive_group()
    graph.add_argument("--step-graph", dest="step_graph", action="store_true", default=None,
                       help="CUDA, experimental: replay the whole env step as one CUDA graph "
                       "(off by default: EnvCfg.capture_step_graph is False until verified on "
                       "a GPU, docs/benchmarks.md)")
    graph.add_argument("--eager-step", dest="step_graph", action="store_false",
                       help="CUDA: launch the env step's torch work eagerly, only the physics "
                       "substeps as a graph (the default)")
    p.add_argument("--eval-interval", type=count(0), default=None, metavar="N",
                   help="contact tasks: every N iterations and at the end of each training "
                   "piece, the on/off contact check (the deterministic policy on near_on and "
                   "near_off in a second env; tensorboard OnOffCheck/*, run.json "
                   "on_off_checks); 0: off (default: off, or the resumed run's)")
    p.add_argument("--eval-worlds", type=count(), default=None, metavar="W",
                   help="worlds per set of the on/off check (default: 16, or the resumed run's)")
    p.add_argument("--eval-steps", type=count(), default=None, metavar="S",
                   help="control steps of the on/off check (default: the whole clip, or the "
                   "resumed run's)")
    add_physics_options(p)
    p.add_argument("--verbose", action="store_true", help="print rsl-rl's full iteration block")
    p.add_argument("--distributed", action="store_true",
                   help="one policy over the processes of a torchrun launch (torchrun "
                   "--nproc-per-node N -m contactmimic.cli.train --distributed ...): each rank "
                   "--num-envs worlds on cuda:LOCAL_RANK (or cpu, gloo), seed + rank; rank 0 "
                   "writes the run folder")
    p.add_argument("--nproc-per-node", type=count(), default=None, metavar="N",
                   help="start the torchrun launch of N processes itself (implies --distributed)")
    return p


def main() -> int:
    parser = build_parser()
    args = parser.parse_args()
    check_physics_option(parser, args)
    args.distributed = args.distributed or args.nproc_per_node is not None
    check_launch(args.distributed, args.device, args.nproc_per_node, sys.argv[1:])
    # Every argument is checked, and the tasks listed, before torch, warp and MuJoCo load.
    from contactmimic.registry import get_task, list_tasks

    if args.list:
        for spec in list_tasks():
            print(f"{spec.name:<40} {spec.description}")
        return 0
    check_device(args.device)
    resumed = _resumed_run(args)
    spec = get_task(args.task or "Track-Stand-Squat")  # fail fast, before heavy imports
    options = task_options(args, resumed)
    spec.check_options(options)
    if spec.options:
        spec.env_cfg(**options)  # a bad clip is one error line before torch and warp start
    check_cfg = on_off_check_cfg(args, spec, options, resumed)

    default_warp_cache()
    import torch

    from contactmimic.rl.runner import RESUME_FILE, ContactMimicRunner

    ranks = setup_distributed(args.distributed, args.device)
    device = ranks.device
    from contactmimic.sim.physics_choice import check_physics

    physics = check_physics(args.physics, device)
    init_warp(device)
    num_envs = args.num_envs or (4096 if device.startswith("cuda") else 8)
    env_cfg = spec.env_cfg(**options)
    env_cfg.seed = args.seed + ranks.rank
    if args.step_graph is not None:
        env_cfg.capture_step_graph = args.step_graph
    if args.contacts_per_world:
        env_cfg.sim.contacts_per_world = args.contacts_per_world
    if args.constraints_per_world:
        env_cfg.sim.constraints_per_world = args.constraints_per_world
    env_cfg.sim.physics, env_cfg.sim.threads = physics, args.threads
    runner_cfg = spec.runner_cfg()
    if args.max_iterations is not None:
        runner_cfg.max_iterations = args.max_iterations
    if args.save_interval is not None:
        runner_cfg.save_interval = args.save_interval
    env_cfg.log_interval_steps = runner_cfg.num_steps_per_env

    if resumed is not None:
        run_dir = Path(args.resume).parent
    else:
        stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        run_dir = (
            Path(args.log_dir)
            / runner_cfg.experiment_name
            / (stamp + (f"_{args.run_name}" if args.run_name else ""))
        )
    record = {
        "task": spec.name,
        "commit": checkout_commit(),
        "card": torch.cuda.get_device_name(device) if device.startswith("cuda") else "cpu",
        "num_envs": num_envs,
        "device": device,
        "seed": args.seed,
        "max_iterations": runner_cfg.max_iterations,
        "resume": args.resume,
        "contacts_per_world": args.contacts_per_world,
        "constraints_per_world": args.constraints_per_world,
        "step_graph": env_cfg.capture_step_graph,
        "physics": physics,
        **({"task_options": options} if options else {}),
        **({"distributed": ranks.record()} if args.distributed else {}),
        **({"on_off_check": check_cfg.record()} if check_cfg is not None else {}),
    }
    earlier_checks = list((resumed or {}).get("on_off_checks") or [])
    if earlier_checks or check_cfg is not None:
        record["on_off_checks"] = earlier_checks
    if resumed is not None:
        record["pieces"] = [*resumed.get("pieces", []), {"resume": args.resume,
                                                          "device": device,
                                                          "num_envs": num_envs,
                                                          "physics": physics,
                                                          "world_size": ranks.world_size}]
    if ranks.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
        write_json(run_dir / "run.json", record)
        write_json(run_dir / "env_cfg.json", to_jsonable(env_cfg))
        write_json(run_dir / "agent_cfg.json", to_jsonable(runner_cfg))

    torch.manual_seed(args.seed + ranks.rank)
    print(f"task {spec.name} | {num_envs} worlds on {device} | physics {physics}"
          + (f" | rank {ranks.rank} of {ranks.world_size}" if args.distributed else "")
          + (f" | run folder {run_dir}" if ranks.is_main else ""), flush=True)
    env = spec.make_env(env_cfg, num_envs=num_envs, device=device)
    train_cfg = runner_cfg.to_rsl_rl(run_name=args.run_name)
    train_cfg["seed"] = args.seed
    with quiet_stdout(not args.verbose):
        runner = ContactMimicRunner(env, train_cfg, device=device, verbose=args.verbose,
                                    log_dir=str(run_dir) if ranks.is_main else None)
    runner.task_name = spec.name
    if check_cfg is not None and ranks.is_main:
        runner.iteration_end = on_off_check(check_cfg, spec, record, runner, device,
                                            run_dir / "run.json")
    start = 0
    if args.resume:
        runner.load(str(args.resume), map_location=device)
        start = runner.current_learning_iteration
        print(f"resumed from {args.resume}: iterations {start} to {runner_cfg.max_iterations}")
    if ranks.is_main:
        (run_dir / "rsl_rl_cfg.json").write_text(json.dumps(to_jsonable(train_cfg), indent=2))
    remaining = runner_cfg.max_iterations - start
    if remaining <= 0:
        print(f"nothing to do: the run already has {start} of {runner_cfg.max_iterations} "
              "iterations (raise --max-iterations)")
        return 0
    t0 = time.monotonic()
    with stop_on_signals(runner):
        runner.learn(num_learning_iterations=remaining, init_at_random_ep_len=True)
    mix = training_mix(env, (resumed or {}).get("training_mix"))
    if mix is not None:
        record["training_mix"] = mix
    record["wall_time_s"] = round(time.monotonic() - t0, 1) + float(
        (resumed or {}).get("wall_time_s", 0.0))
    if runner.stop_reason is None:
        record["iterations"] = runner.current_learning_iteration + 1
        if ranks.is_main:
            write_json(run_dir / "run.json", record)
            print(f"done: checkpoints and tensorboard events in {run_dir}")
        return 0
    record["interrupted"] = runner.stop_reason
    if ranks.is_main and runner.stopped_checkpoint is None:  # no iteration finished
        write_json(run_dir / "run.json", record)
        print(f"{runner.stop_reason}: stopped before the first iteration finished; nothing new "
              f"to save in {run_dir}", flush=True)
    elif ranks.is_main:
        record["iterations"] = runner.current_learning_iteration + 1
        write_json(run_dir / "run.json", record)
        print(f"{runner.stop_reason}: saved {runner.stopped_checkpoint} (continue with "
              f"cm-train --resume {run_dir / RESUME_FILE})", flush=True)
    return 128 + int(getattr(signal, runner.stop_reason, 0))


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
def stop_on_signals(runner: Any) -> Iterator[None]:
    """While training: the first SIGINT (Ctrl-C) or SIGTERM asks the runner to stop at its
    next safe point and save; a second one aborts at once."""

    def handler(signum: int, frame: Any) -> None:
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


def training_mix(env: Any, earlier: dict | None) -> dict[str, Any] | None:
    """What the run was taught: the share of each kind of episode (near + on, near + off,
    far + off, far + on, removed) its probabilities give and the share actually started,
    over every piece of the run (``earlier``: the resumed run's record); None for tasks
    without the contact command."""
    cmd = env.command_manager.terms.get("motion")
    if cmd is None or not hasattr(cmd, "configured_mix"):
        return None
    from contactmimic.tasks.contact.mdp.contact_command import VARIANTS

    kinds = getattr(cmd, "episode_kind_names", VARIANTS)  # a motion set adds ``mixed``
    counts = dict(zip(kinds, cmd.episodes_started.cpu().tolist(), strict=True))
    for k, v in ((earlier or {}).get("episodes_started") or {}).items():
        counts[k] = counts.get(k, 0.0) + float(v)
    total = sum(counts.values())
    return {"configured": {k: round(v, 4) for k, v in cmd.configured_mix().items()},
            "started": {k: round(v / max(total, 1.0), 4) for k, v in counts.items()},
            "episodes_started": {k: int(v) for k, v in counts.items()}}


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
