"""Key numbers of a training run's curve from its tensorboard events, as Markdown
(``tools/summarize_run.py``, and the ``curve.md`` of a shipped policy).

With ``per_step``, each ``Episode_Reward/<term>`` (an episode sum per second of the maximum
episode time) is turned into the term's mean unweighted value per control step of the
episodes that ended: x * T_max / (length_s * weight) with the run's env_cfg.json (a ratio
of the window's means). That separates "the term got better" from "episodes got longer". Rows
from before the first full episode time (cm-train starts rsl-rl with random initial episode
lengths) overstate the length and so understate the value.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

from contactmimic.errors import ContactMimicError

DEFAULT_TAGS = (
    "Train/mean_reward",
    "Train/mean_episode_length",
    "Episode_Reward/motion_body_pos",
    "Episode_Reward/motion_global_anchor_pos",
    "Metrics/motion/error_body_pos",
    "Perf/total_fps",
)

KIND_TAGS = tuple(
    f"Kind/{kind}/{rate}"
    for rate in ("hit_rate", "false_contact", "failure_rate", "episode_length_s")
    for kind in ("near_on", "far_on", "near_off", "far_off", "removed", "stand"))
"""Label on vs off per kind of episode (``tasks/contact/mdp/episode_kind_stats.py``), the
order of the second table of a contact task's curve."""

Scalars = dict[str, list[tuple[int, float]]]


def load_scalars(run_dir: Path) -> Scalars:
    """Every scalar series of the run's tensorboard events: tag -> [(iteration, value)]."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


def per_step_values(scalars: Scalars, env_cfg: dict) -> Scalars:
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


def select_tags(scalars: Scalars, wanted: Sequence[str]) -> list[str]:
    """The tags asked for, in order; a tag ending in "/" selects every scalar under it."""
    return [t for want in wanted for t in sorted(scalars)
            if t == want or (want.endswith("/") and t.startswith(want))]


def curve_table(scalars: Scalars, tags: Sequence[str], every: int) -> str:
    """A Markdown table of ``tags`` every ``every`` iterations (and the last one)."""
    steps = sorted({s for t in tags for s, _ in scalars[t]})
    if not steps:
        raise ContactMimicError("no scalars of these tags in the run's events; check the run "
                                "folder and --tags")
    picked = [s for s in steps if s % every == 0] + ([steps[-1]] if steps[-1] % every else [])
    lines = ["| iteration | " + " | ".join(tags) + " |", "|---" * (len(tags) + 1) + "|"]
    series = {t: dict(scalars[t]) for t in tags}
    for s in picked:
        vals = [f"{series[t][s]:.3f}" if not math.isnan(series[t].get(s, math.nan)) else "-"
                for t in tags]
        lines.append(f"| {s} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def run_curve(run_dir: Path, every: int = 50, tags: Sequence[str] = DEFAULT_TAGS,
              per_step: bool = False, last: int | None = None) -> tuple[str, Scalars]:
    """The Markdown curve of a run folder and the series it shows, up to iteration ``last``
    (a shipped checkpoint's; None: the whole run)."""
    scalars = load_scalars(run_dir)
    if last is not None:
        scalars = {t: [(s, v) for s, v in series if s <= last] for t, series in scalars.items()}
        scalars = {t: series for t, series in scalars.items() if series}
    if not scalars:
        raise ContactMimicError(f"no scalars found in {run_dir}; pass a cm-train run folder")
    if per_step:
        env_cfg = json.loads((run_dir / "env_cfg.json").read_text())
        scalars = per_step_values(scalars, env_cfg)
    chosen = select_tags(scalars, tags)
    table = curve_table(scalars, chosen, every)
    kinds = [t for t in KIND_TAGS if t in scalars and t not in chosen]
    if kinds:
        table += ("\nLabel on vs off per kind of episode (task pairs in contact where the "
                  "label is on, hit_rate, and where it is off, false_contact; failures and "
                  "length of the episodes that ended):\n\n" + curve_table(scalars, kinds, every))
    return table, {t: scalars[t] for t in (*chosen, *kinds)}


ON_OFF_COLUMNS = (
    ("contact bodies on", "near_on/contact_bodies"),
    ("off", "near_off/contact_bodies"),
    ("on/off", "on_off_ratio/contact_bodies"),
    ("impulse on (N s)", "near_on/contact_impulse_Ns"),
    ("off", "near_off/contact_impulse_Ns"),
    ("on/off", "on_off_ratio/contact_impulse_Ns"),
    ("failure on", "near_on/failure_rate"),
    ("off", "near_off/failure_rate"),
    ("MPJPE on (cm)", "near_on/mpjpe_cm"),
    ("off", "near_off/mpjpe_cm"),
    ("root at the lowest on (cm)", "near_on/low_root_offset_cm"),
    ("off", "near_off/low_root_offset_cm"),
)
"""The on/off check's columns (``rl/on_off_check.py``, tags ``OnOffCheck/<set>/<metric>``)."""


def on_off_table(scalars: Scalars) -> str | None:
    """A Markdown table of the run's on/off contact checks (``cm-train --eval-interval``),
    one row per check: near_on vs near_off contact bodies and impulse with their ratio,
    failure and MPJPE; None for a run without checks."""
    series = {tag: dict(scalars.get(f"OnOffCheck/{tag}", [])) for _, tag in ON_OFF_COLUMNS}
    steps = sorted({s for values in series.values() for s in values})
    if not steps:
        return None
    lines = ["| iteration | " + " | ".join(name for name, _ in ON_OFF_COLUMNS) + " |",
             "|---" * (len(ON_OFF_COLUMNS) + 1) + "|"]
    for s in steps:
        vals = [f"{series[tag][s]:.2f}" if s in series[tag] else "-" for _, tag in ON_OFF_COLUMNS]
        lines.append(f"| {s} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def run_on_off_section(run_dir: Path, last: int | None = None) -> str:
    """The on/off check section of a run folder's curve, up to iteration ``last`` (None:
    the whole run); empty for a run without checks."""
    scalars = load_scalars(run_dir)
    if last is not None:
        scalars = {t: [(s, v) for s, v in series if s <= last] for t, series in scalars.items()}
    table = on_off_table(scalars)
    if table is None:
        return ""
    return ("\n## On/off contact check\n\nThe deterministic policy from frame 0 on near_on "
            "and near_off\n(`cm-train --eval-interval`; ratio: on / max(off, floor), "
            "docs/metrics.md).\n\n" + table)
