"""The options of cm-train (``cli/train.py``), checked before anything heavy loads."""

from __future__ import annotations

import argparse

from contactmimic.cli.args import SEED, Parser, add_physics_options, count

DESCRIPTION = "cm-train: train a registered task with rsl-rl's OnPolicyRunner."
"""``cm-train --help``'s first line."""


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="cm-train", description=DESCRIPTION)
    _add_task_options(p)
    _add_run_options(p)
    _add_check_options(p)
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


def _add_task_options(p: argparse.ArgumentParser) -> None:
    """The task and what its env config takes."""
    p.add_argument("--task", default=None,
                   help="registered task id (default: Track-Stand-Squat, or the resumed run's)")
    p.add_argument("--list", action="store_true", help="print the registered tasks and exit")
    p.add_argument("--clip", default=None, metavar="CLIP.npz",
                   help="Contact-Clip tasks: the labelled clip with its object (e.g. from "
                   "tools/import_humoto.py)")
    p.add_argument("--target", default=None, metavar="BODY:PART,...",
                   help="Contact-Clip tasks: target contact pairs (default: the clip's)")
    p.add_argument("--mode", default=None, choices=("balanced", "tp_fp"),
                   help="contact tasks: the label-matching reward mode (default: the motion's, or "
                   "the clip's for Contact-Clip)")
    p.add_argument("--clips", nargs="+", default=None, metavar="CLIP.npz",
                   help="Contact-Multi: the labelled clips trained in one policy")
    p.add_argument("--mix-contact-groups", nargs="+", default=None, metavar="A:B",
                   help="Contact-Multi: motions whose contact labels are swapped per episode")
    p.add_argument("--mix-contact-prob", type=float, default=None, metavar="P",
                   help="Contact-Multi: probability of a swapped-label episode (default 0.3 "
                   "with --mix-contact-groups)")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """The run's size, device, folder, saves and the simulator's buffers."""
    p.add_argument(
        "--num-envs",
        type=count(),
        default=None,
        help="parallel worlds (default: the task's EnvCfg.num_envs, 4096, on cuda; at most "
             "8 on cpu)",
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
                       help="CUDA: replay the whole env step as one CUDA graph (the default, "
                       "EnvCfg.capture_step_graph; a step that cannot be captured runs eagerly "
                       "with a one-line warning)")
    graph.add_argument("--eager-step", dest="step_graph", action="store_false",
                       help="CUDA: launch the env step's torch work eagerly, only the physics "
                       "substeps as a graph")


def _add_check_options(p: argparse.ArgumentParser) -> None:
    """The on/off contact check during training."""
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
