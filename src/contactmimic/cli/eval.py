"""cm-eval: the paper's evaluation of a checkpoint (four trajectory sets, metrics, tables,
arrow plots), comparisons of several runs, the linear probe, and all runs at once."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from contactmimic.cli.args import SEED, Parser, add_physics_options, check_physics_option, count
from contactmimic.cli.common import check_device, default_warp_cache, init_warp, run_cli
from contactmimic.errors import CheckpointError
from contactmimic.managers.command_protocols import ContactReference, MotionSetCommand
from contactmimic.utils.kernel_notice import kernels_ready
from contactmimic.utils.text import plural

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg
    from contactmimic.rl.policy_loader import LoadedPolicy


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="cm-eval", description=__doc__)
    p.add_argument("--checkpoint", default=None, help="model_N.pt of a contact task run")
    p.add_argument("--policy", default=None,
                   help="a shipped policy folder (policies/<Task>) instead of --checkpoint")
    p.add_argument("--compare", nargs="+", default=None, metavar="CKPT",
                   help="evaluate several checkpoints and put them side by side")
    p.add_argument("--all", default=None, metavar="RUNS_DIR",
                   help="evaluate the latest checkpoint of every run under RUNS_DIR")
    p.add_argument("--probe", action="store_true", help="also run the linear probe")
    p.add_argument("--episodes", type=count(), default=16, help="episodes per trajectory set")
    p.add_argument("--out", default=None, help="output folder (default: <run>/eval)")
    p.add_argument("--results-md", default=None,
                   help="with --all: write the combined tables here (e.g. docs/results.md)")
    p.add_argument("--device", default=None, help="cuda, cuda:N or cpu")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--max-steps", type=count(), default=None,
                   help="cap the steps per episode (default: the whole clip; for quick checks)")
    p.add_argument("--no-terminations", action="store_true",
                   help="run every episode to the end of the clip")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bars (they show only on a terminal anyway)")
    add_physics_options(p)
    p.add_argument("--obs-noise", action="store_true",
                   help="keep the training observation noise (default: off, so tables "
                        "move only with the policy and the seed)")
    return p


def evaluate(ckpt: Path, args: argparse.Namespace) -> list[dict[str, Any]]:
    """The evaluation of a checkpoint: one result, or one per motion of a motion set."""
    from contactmimic.rl.policy_loader import PlaySettings, load_policy, read_run

    task = read_run(ckpt)["task"]  # a wrong file is reported before warp and the env
    import torch

    from contactmimic.sim.physics_choice import check_physics
    from contactmimic.sim.simulator import resolve_device

    device = resolve_device(args.device)
    physics = check_physics(getattr(args, "physics", None), device)
    init_warp(device)
    torch.manual_seed(args.seed)
    # No pushes, and by default no observation noise: tables move only with the policy and
    # the seed.
    settings = PlaySettings(num_envs=args.episodes, terminations=not args.no_terminations,
                            obs_noise=bool(getattr(args, "obs_noise", False)), seed=args.seed,
                            physics=physics, threads=getattr(args, "threads", None))
    loaded = load_policy(ckpt, device, settings,
                         configure=lambda cfg: _require_contact_task(cfg, task))
    cmd = loaded.env.command_manager.find(ContactReference)
    motion_set = cmd if isinstance(cmd, MotionSetCommand) else None  # each motion on its own
    results = []
    for motion in motion_set.motion_names if motion_set is not None else (None,):
        if motion_set is not None:
            motion_set.focus_motion(motion)
        results.append(_evaluate_sets(loaded, cmd, motion, ckpt, args, settings.obs_noise))
    return results


def _evaluate_sets(loaded: LoadedPolicy, cmd: ContactReference, motion: str | None, ckpt: Path,
                   args: argparse.Namespace, obs_noise: bool) -> dict[str, Any]:
    """The four trajectory sets of the command's (focused) motion."""
    from contactmimic.eval.metrics import summarize
    from contactmimic.eval.probe import ProbeRecorder
    from contactmimic.eval.rollout import SETS, run_set, seed_of_set, set_spec, set_steps
    from contactmimic.utils.progress import progress_bar

    spec, env, run = loaded.spec, loaded.env, loaded.run
    key_joint = spec.clip_key_joint(cmd.clip.metadata, motion)
    label = spec.name if motion is None else f"{spec.name}[{motion}]"
    probe = ProbeRecorder(loaded.actor) if args.probe else None
    sets, ref, seeds = {}, {}, {}
    for name in SETS:
        seeds[name] = seed_of_set(args.seed, name)  # every set on episodes of its own
        with progress_bar(set_steps(cmd, args.max_steps), f"{label} {name} "
                          f"({plural(args.episodes, 'episode')})", quiet=args.quiet) as bar:
            rollout = run_set(env, loaded.policy, name, key_joint, max_steps=args.max_steps,
                              on_step=probe.after_policy if probe else None, progress=bar,
                              seed=seeds[name])
        kernels_ready()  # the first set compiled them: say it is done
        sets[name] = summarize(rollout)
        ref[name] = _reference_count(cmd, name)
    result = {"task": label, "checkpoint": str(ckpt), "episodes": args.episodes,
              "trained": {"iterations": loaded.iterations, "num_envs": run.get("num_envs"),
                          "device": run.get("device")},
              "seed": args.seed, "set_seeds": seeds,
              "set_keypoints": {s: "far" if set_spec(cmd, s)["far"] else "near" for s in SETS},
              "key_joint": key_joint, "sets": sets,
              "ref_contact_bodies": ref, "terminations": not args.no_terminations,
              "obs_noise": obs_noise, "max_steps": args.max_steps,
              "physics": env.sim.physics}
    if motion is not None:
        result["motion"] = motion
    if probe is not None:
        result["probe"] = probe.report(seed=args.seed)
    return result


def _require_contact_task(cfg: EnvCfg, task: str) -> None:
    """The trajectory sets need the clip's object and contact labels: refused before the
    env is built."""
    if not cfg.scene.objects:
        raise CheckpointError(f"cm-eval needs a contact task; {task} has no object (use a "
                              "task from `cm-train --list` with an object)")


def _reference_count(cmd: ContactReference, set_name: str) -> float:
    """The clip's Ref: mean number of bodies on the target part in the reference labels of
    the keypoints this set tracks (0 for far keypoints)."""
    from contactmimic.eval.rollout import set_spec

    spec = set_spec(cmd, set_name)
    if spec["far"]:
        return 0.0
    parts = [cmd.part_names.index(p) for p in cmd.clip.metadata["target_parts"]]
    return float(cmd.orig_labels[:, :, parts].amax(-1).sum(-1).mean())


def main() -> int:
    parser = build_parser()
    args = parser.parse_args()
    check_physics_option(parser, args)
    check_device(args.device)
    default_warp_cache()
    from contactmimic.eval.report import (
        LEGEND,
        comparison_table,
        controllability_table,
        result_header,
        write_outputs,
    )
    from contactmimic.rl.policy_loader import latest_checkpoint, policy_file
    from contactmimic.rl.shipped import output_folder

    if args.results_md and not args.all:
        raise CheckpointError("--results-md writes the page of `--all RUNS_DIR`; add --all "
                              "(e.g. cm-eval --all policies/ --results-md docs/results.md)")
    if args.results_md and Path(args.results_md).is_dir():
        raise CheckpointError(f"--results-md {args.results_md} is a folder; give the Markdown "
                              "file to write, e.g. docs/results.md")
    if args.all:
        runs = sorted(p.parent for p in Path(args.all).rglob("run.json"))
        ckpts = [c for c in (latest_checkpoint(r) for r in runs) if c is not None]
        if not ckpts:
            raise CheckpointError(f"no run folders with checkpoints under {args.all}")
        per_ckpt = [evaluate(c, args) for c in ckpts]
        for c, rs in zip(ckpts, per_ckpt, strict=True):
            for r in rs:
                write_outputs(r, _eval_folder(c.parent / "eval", r))
        results = [r for rs in per_ckpt for r in rs]
        if args.results_md:
            from contactmimic.eval.results_doc import results_page

            page = Path(args.results_md)
            page.parent.mkdir(parents=True, exist_ok=True)
            page.write_text(results_page(results, page))
        print(f"evaluated {plural(len(results), 'run')}")
        return 0
    if args.compare:
        results = [r for c in args.compare for r in evaluate(Path(c), args)]
        out = Path(args.out or "eval_compare")
        out.mkdir(parents=True, exist_ok=True)
        from contactmimic.eval.report import arrow_plots

        md = ("## Necessity (near + on)\n\n" + comparison_table(results, ("near_on",))
              + "\n\n## Ablation (near + on vs near + off)\n\n"
              + comparison_table(results, ("near_on", "near_off")) + "\n\n" + LEGEND + "\n")
        (out / "compare.md").write_text(md)
        (out / "compare.json").write_text(json.dumps(results, indent=2))
        arrow_plots(results, out)
        print(md)
        return 0
    if not args.checkpoint and not args.policy:
        raise CheckpointError("pass --checkpoint model_N.pt, --policy policies/<Task>, "
                              "--compare A.pt B.pt or --all DIR")
    ckpt = policy_file(args.checkpoint, args.policy)
    out, note = output_folder(ckpt.parent, "eval", args.out)
    for result in evaluate(ckpt, args):
        paths = write_outputs(result, _eval_folder(out, result))
        if "motion" in result:
            print(f"## {result['motion']}")
        print(result_header(result))
        print(controllability_table(result))
        print(LEGEND)
        if "probe" in result:
            print("probe:", json.dumps(result["probe"]))
        print("wrote " + ", ".join(str(p) for p in paths))
    if note:
        print(note)
    return 0


def _eval_folder(out: Path, result: dict[str, Any]) -> Path:
    """Where a result's files go: ``out``, or ``out/<motion>`` for a motion of a set."""
    return out / result["motion"] if "motion" in result else out


def entry() -> int:
    return run_cli(main)


if __name__ == "__main__":
    raise SystemExit(entry())
