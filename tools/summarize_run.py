"""Key numbers of a training run's curve from its tensorboard events, as Markdown.

python tools/summarize_run.py logs/track_stand_squat/<run> --every 50
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

DEFAULT_TAGS = (
    "Train/mean_reward",
    "Train/mean_episode_length",
    "Episode_Reward/motion_body_pos",
    "Episode_Reward/motion_global_anchor_pos",
    "Metrics/motion/error_body_pos",
    "Perf/total_fps",
)


def load_scalars(run_dir: Path) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--every", type=int, default=50)
    p.add_argument("--tags", nargs="*", default=list(DEFAULT_TAGS))
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    scalars = load_scalars(args.run_dir)
    # a tag ending in "/" selects every scalar under that prefix
    tags = [t for want in args.tags for t in sorted(scalars)
            if t == want or (want.endswith("/") and t.startswith(want))]
    steps = sorted({s for t in tags for s, _ in scalars[t]})
    if not steps:
        raise SystemExit(f"no scalars found in {args.run_dir}")
    picked = [s for s in steps if s % args.every == 0] + (
        [steps[-1]] if steps[-1] % args.every else []
    )
    print("| iteration | " + " | ".join(tags) + " |")
    print("|---" * (len(tags) + 1) + "|")
    for s in picked:
        vals = []
        for t in tags:
            d = dict(scalars[t])
            vals.append(f"{d[s]:.3f}" if s in d else "-")
        print(f"| {s} | " + " | ".join(vals) + " |")
    if args.json:
        args.json.write_text(json.dumps({t: scalars[t] for t in tags}))


if __name__ == "__main__":
    main()
