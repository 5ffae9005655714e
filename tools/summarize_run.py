"""Key numbers of a training run's curve from its tensorboard events, as Markdown
(``contactmimic.eval.training_curve``; ``--per-step`` is explained there), and the run's
pieces from its run.json (``contactmimic.rl.run_pieces``).

python tools/summarize_run.py logs/track_stand_squat/<run> --every 50
python tools/summarize_run.py logs/sit_and_squat/<run> --per-step \
    --tags Episode_Reward/contact_label_match
"""

from __future__ import annotations

import json
from pathlib import Path

from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import run_cli
from contactmimic.eval.training_curve import DEFAULT_TAGS, run_curve, run_on_off_section
from contactmimic.rl.run_pieces import earlier_pieces, pieces_section, resolve_commits


def main() -> int:
    p = Parser(description=summary(__doc__))
    p.add_argument("run_dir", type=Path)
    p.add_argument("--every", type=count(), default=50)
    p.add_argument("--tags", nargs="*", default=list(DEFAULT_TAGS))
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--per-step", action="store_true",
                   help="Episode_Reward/* as mean unweighted term value per step")
    args = p.parse_args()
    table, series = run_curve(args.run_dir, args.every, args.tags, args.per_step)
    print(table, end="")
    run_json = args.run_dir / "run.json"
    if run_json.is_file():  # every piece of the run, commits found where this is a checkout
        run = json.loads(run_json.read_text())
        print(pieces_section(resolve_commits(earlier_pieces(run))), end="")
    print(run_on_off_section(args.run_dir), end="")  # cm-train --eval-interval runs
    if args.json:
        args.json.write_text(json.dumps(series))
    return 0


if __name__ == "__main__":
    raise SystemExit(run_cli(main))
