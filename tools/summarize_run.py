"""Key numbers of a training run's curve from its tensorboard events, as Markdown.

python tools/summarize_run.py logs/track_stand_squat/<run> --every 50
python tools/summarize_run.py logs/sit_and_squat/<run> --per-step \
    --tags Episode_Reward/contact_label_match

With ``--per-step``, each ``Episode_Reward/<term>`` (an episode sum per second of the maximum
episode time) is turned into the term's mean unweighted value per control step of the
episodes that ended: x * T_max / (length_s * weight) with the run's env_cfg.json (a ratio
of the window's means). That separates "the term got better" from "episodes got longer". Rows
from before the first full episode time (cm-train starts rsl-rl with random initial episode
lengths) overstate the length and so understate the value.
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


def per_step_values(
    scalars: dict[str, list[tuple[int, float]]], env_cfg: dict
) -> dict[str, list[tuple[int, float]]]:
    """Episode_Reward/<term> -> mean unweighted value per step (see the module doc)."""
    t_max = float(env_cfg["episode_length_s"])
    length = dict(scalars.get("Episode/length_s", []))
    out = dict(scalars)
    for tag, series in scalars.items():
        name = tag.removeprefix("Episode_Reward/")
        if name == tag or name not in env_cfg["rewards"]:
            continue
        w = float(env_cfg["rewards"][name]["weight"])
        out[tag] = [(s, v * t_max / (length[s] * w)) for s, v in series
                    if length.get(s, 0.0) > 0.0]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--every", type=int, default=50)
    p.add_argument("--tags", nargs="*", default=list(DEFAULT_TAGS))
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--per-step", action="store_true",
                   help="Episode_Reward/* as mean unweighted term value per step")
    args = p.parse_args()
    scalars = load_scalars(args.run_dir)
    if args.per_step:
        scalars = per_step_values(scalars, json.loads((args.run_dir / "env_cfg.json").read_text()))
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
