"""Print how the reference of each contact task scores on its own contact rewards.

    python tools/reference_scores.py                 # every motion of the contact family
    python tools/reference_scores.py --task Pick-Up-Box --frames 32
    python tools/reference_scores.py --task Contact-Clip --clip data/my/NAME.npz

A robot held exactly on the near reference should score r_cd- = 0 and a label match >= 0.9,
and be penalised when the task labels are flipped (``eval/reference_score.py``).
"""

from __future__ import annotations

import sys

from contactmimic.cli.args import Parser, count, summary
from contactmimic.cli.common import default_warp_cache, init_warp, run_cli
from contactmimic.eval.reference_score import TABLE_HEAD, reference_env, score_reference
from contactmimic.tasks.contact.settings import registered_motions


def main() -> int:
    p = Parser(description=summary(__doc__))
    p.add_argument("--task", action="append", default=None, help="task id (repeatable)")
    p.add_argument("--clip", default=None, help="Contact-Clip: the clip to score")
    p.add_argument("--frames", type=count(), default=16, help="frames per clip (>= 1)")
    args = p.parse_args()
    default_warp_cache()
    init_warp("cpu")
    options = {"clip": args.clip} if args.clip else {}
    print(TABLE_HEAD)
    ok = True
    for task in args.task or [m.name for m in registered_motions()]:
        score = score_reference(reference_env(task, args.frames, **options), task)
        print(score.row(), flush=True)
        ok &= score.passes
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(run_cli(main))
