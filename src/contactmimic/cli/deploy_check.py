"""cm-deploy-check: run a shipped ``policy.onnx`` in plain C MuJoCo at the robot's rates
(PD loop 1 kHz, policy 50 Hz) from its files alone, and report the paper's metrics beside
cm-eval's (docs/deploy.md). Imports neither torch nor warp."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from contactmimic.cli.args import Parser, count, positive_float, summary
from contactmimic.cli.common import run_cli
from contactmimic.errors import ContactMimicError
from contactmimic.utils.gl_backend import choose_offscreen_gl
from contactmimic.utils.text import plural

if TYPE_CHECKING:
    from contactmimic.deploy.check import DeployCheck
    from contactmimic.deploy.inputs import LabelSchedule, PolicyFiles
    from contactmimic.deploy.plant import DeployPlant, Perturbation
    from contactmimic.deploy.video import PlantVideo


def build_parser() -> Parser:
    p = Parser(prog="cm-deploy-check", description=summary(__doc__))
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--policy", type=Path, help="a shipped folder: policies/<Task>")
    src.add_argument("--onnx", type=Path, help="an exported policy.onnx (with --clip)")
    p.add_argument("--clip", type=Path, help="the reference clip (default: the policy's)")
    p.add_argument("--scene", type=Path, help="MJCF of the scene (default: scene.xml beside "
                   "the ONNX file)")
    p.add_argument("--contact", choices=("clip", "on", "off"), action="append",
                   help="contact label: the clip's (cm-eval near+on), off (near+off) or on in "
                   "every frame; repeat for several runs (default: clip and off)")
    p.add_argument("--toggle", action="append", default=[], metavar="TIME:MODE",
                   help="switch the label at TIME seconds, e.g. 3.0:off (repeatable)")
    p.add_argument("--pd-rate", type=positive_float, default=1000.0, metavar="HZ",
                   help="joint PD loop rate (default 1000)")
    p.add_argument("--latency-ms", type=float, help="perturbation: observation-to-target delay")
    p.add_argument("--kp-scale", type=positive_float, help="perturbation: PD stiffness factor")
    p.add_argument("--friction-scale", type=positive_float,
                   help="perturbation: sliding friction factor of every geom")
    p.add_argument("--push", type=count(1), metavar="N",
                   help="perturbation: N random pushes per episode")
    p.add_argument("--push-speed", type=positive_float, default=0.5,
                   help="root velocity change of one push, m/s (default 0.5)")
    p.add_argument("--episodes", type=count(1), default=1,
                   help="episodes per run (they differ only by the random pushes)")
    p.add_argument("--max-steps", type=count(1), help="stop each episode after this many steps")
    p.add_argument("--seed", type=count(0), default=0)
    p.add_argument("--video", type=Path, help="MP4 of the first run's first episode")
    p.add_argument("--eval-json", type=Path,
                   help="cm-eval's results.json to compare with (default: <policy>/eval/)")
    p.add_argument("--out", type=Path, help="where deploy.md / deploy.json go (default: "
                   "<policy>/deploy, or beside the ONNX file)")
    p.add_argument("--onboard", action="store_true",
                   help="refuse a policy whose observation needs an estimate of the robot's "
                   "world state (what the G1 does not measure: docs/deploy.md)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def perturbations(args: argparse.Namespace) -> list[Perturbation]:
    """The nominal robot, then each perturbation asked for on its own."""
    from contactmimic.deploy.plant import Perturbation

    out = [Perturbation()]
    if args.latency_ms is not None:
        if args.latency_ms < 0:
            raise ContactMimicError(f"--latency-ms {args.latency_ms:g} is negative; give 0 or more")
        out.append(Perturbation(latency_ms=args.latency_ms))
    if args.kp_scale is not None:
        out.append(Perturbation(kp_scale=args.kp_scale))
    if args.friction_scale is not None:
        out.append(Perturbation(friction_scale=args.friction_scale))
    if args.push is not None:
        out.append(Perturbation(pushes=args.push, push_speed=args.push_speed))
    return out


def label_modes(check: DeployCheck, files: PolicyFiles, args: argparse.Namespace,
                toggles: tuple[tuple[float, str], ...]) -> list[str]:
    """The contact labels each run starts with (--contact; default the clip's, then off)."""
    if check.contract.contact is None:
        if args.contact or toggles:
            raise ContactMimicError(f"policy {files.onnx} has no contact command; drop "
                                    "--contact / --toggle")
        return ["clip"]
    modes: list[str] = args.contact or (["clip"] if toggles else ["clip", "off"])
    if toggles and len(modes) > 1:
        raise ContactMimicError("--toggle needs one --contact (the label it starts with)")
    return modes


def run_all(check: DeployCheck, args: argparse.Namespace, schedules: list[LabelSchedule],
            steps: int) -> tuple[list[dict[str, Any]], PlantVideo | None]:
    """Every perturbation with every label schedule: the rows of the report, and the video
    of the first run (with --video)."""
    from contactmimic.utils.progress import progress_bar

    conditions = perturbations(args)
    video: PlantVideo | None = None
    rows = []
    bar = progress_bar(len(conditions) * len(schedules) * args.episodes * steps,
                       "deploy check", quiet=args.quiet)
    with bar:
        for pert in conditions:
            for schedule in schedules:
                hook = None
                if args.video is not None and video is None:
                    from contactmimic.deploy.video import PlantVideo

                    def hook(plant: DeployPlant) -> None:
                        nonlocal video
                        if video is None:
                            video = PlantVideo(plant, args.video)

                def on_step(_k: int) -> None:
                    bar.update(1)
                    if video is not None and len(video.frames) < steps:
                        video.capture()

                metrics = check.run(schedule, pert, args.episodes, args.max_steps, args.seed,
                                    on_step=on_step, plant_hook=hook)
                rows.append({"perturbation": pert.label(), "labels": schedule.describe(),
                             "metrics": metrics})
    return rows, video


def report_head(check: DeployCheck, files: PolicyFiles, args: argparse.Namespace,
                steps: int, evaluation: dict[str, Any] | None) -> str:
    """The report's title and what ran, with where the cm-eval rows come from."""
    from contactmimic.deploy.check import eval_physics, eval_source

    c = check.contract
    head = (f"# Deploy check: {c.task}\n\n`{files.onnx}` in C MuJoCo, PD loop "
            f"{args.pd_rate:g} Hz, policy {1.0 / c.control_dt:g} Hz, "
            f"{plural(args.episodes, 'episode')} per run of up to {plural(steps, 'step')} "
            "(`steps`: the steps each run's episodes ran; `ended`: why they stopped).\n\n")
    if evaluation is None:
        head += "(No cm-eval results beside it: run `cm-eval --policy ...` to compare.)\n\n"
    else:
        head += (f"cm-eval rows: `{eval_source(args.policy, args.eval_json)}`, "
                 f"{plural(int(evaluation.get('episodes', 0)), 'episode')} per set, "
                 + ("the whole clip" if evaluation.get("max_steps") is None
                    else f"at most {evaluation['max_steps']} steps")
                 + f", {eval_physics(evaluation)}.\n\n")
    return head


def main() -> int:
    args = build_parser().parse_args()
    if args.video is not None:  # before MuJoCo is imported: it reads MUJOCO_GL once
        choose_offscreen_gl()
    from contactmimic.deploy.inputs import (
        LabelSchedule,
        OnnxPolicy,
        check_clip_toggles,
        parse_toggle,
        resolve_files,
        resolve_onnx,
    )

    # numpy and onnxruntime only: a wrong file or toggle answers before MuJoCo loads
    onnx = resolve_onnx(args.policy, args.onnx)
    policy = OnnxPolicy(onnx)
    files = resolve_files(onnx, args.clip, args.scene, policy.metadata.get("clip", ""))
    toggles = tuple(parse_toggle(t) for t in args.toggle)
    check_clip_toggles(toggles, files.clip, args.max_steps)
    from contactmimic.deploy.check import DeployCheck, eval_results, report_table
    from contactmimic.deploy.contract import require_onboard
    from contactmimic.rl.shipped import output_folder

    check = DeployCheck.load(files, policy, args.pd_rate)
    if args.onboard:
        require_onboard(check.contract, str(files.onnx))
    schedules = [LabelSchedule(m, toggles) for m in label_modes(check, files, args, toggles)]
    steps = check.steps(args.max_steps)
    rows, video = run_all(check, args, schedules, steps)
    evaluation = eval_results(args.policy, args.eval_json)
    table = report_table(rows, evaluation)
    out, note = output_folder(args.policy or files.onnx.parent, "deploy", args.out)
    out.mkdir(parents=True, exist_ok=True)
    c = check.contract
    head = report_head(check, files, args, steps, evaluation)
    (out / "deploy.md").write_text(head + table + "\n")
    (out / "deploy.json").write_text(json.dumps(
        {"task": c.task, "onnx": str(files.onnx), "pd_rate_hz": args.pd_rate,
         "episodes": args.episodes, "steps": steps, "runs": rows}, indent=2))
    print(head.split("\n\n", 1)[1].strip() + "\n")
    print(table)
    written = [out / "deploy.md", out / "deploy.json"]
    if video is not None:
        written.append(video.save(1.0 / c.control_dt))
    print("wrote " + ", ".join(str(p) for p in written))
    if note:
        print(note)
    return 0


def entry() -> int:
    return run_cli(main)


if __name__ == "__main__":
    raise SystemExit(entry())
