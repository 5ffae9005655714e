"""Ship a trained run as ``policies/<Task>/`` (``contactmimic.rl.ship``: what the folder
holds): what ``cm-play --policy`` and ``cm-eval --policy`` load on a CPU with no training.

    python tools/ship_policy.py logs/sit_and_squat/<run> [--checkpoint model_N.pt]
        [--out policies/Sit-And-Squat] [--keep-resume] [--earlier-pieces RUN_JSON]
"""

from __future__ import annotations

from pathlib import Path

from contactmimic.cli.args import Parser, summary
from contactmimic.cli.common import run_cli
from contactmimic.rl.ship import ship_run
from contactmimic.utils.text import plural


def main() -> int:
    p = Parser(description=summary(__doc__))
    p.add_argument("run", type=Path, help="a cm-train run folder")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the latest")
    p.add_argument("--out", type=Path, default=None, help="default: policies/<Task>")
    p.add_argument("--keep-resume", action="store_true",
                   help="also copy resume.pt, to continue training later")
    p.add_argument("--earlier-pieces", type=Path, default=None, metavar="RUN_JSON",
                   help="a run.json whose pieces precede the run's first (one that resumed a "
                        "state whose run.json did not travel with it), e.g. the replaced "
                        "policies/<Task>/run.json")
    args = p.parse_args()
    out, run = ship_run(args.run, args.checkpoint, args.out, args.keep_resume,
                        args.earlier_pieces)
    print(f"shipped {run['task']} ({plural(int(run['iterations']), 'iteration')}) to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(run_cli(main))
