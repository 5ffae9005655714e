"""Regenerate the shipped clips: the ten authored motions (original + far variant), their
contact-label timelines and the table in data/humoto_clips/README.md.

    python tools/make_clips.py            # all ten motions (~1 min on 2 CPU cores)
    python tools/make_clips.py Sit-And-Squat Pick-Up-Box
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from contactmimic.motion.clip import save_clip
from contactmimic.retarget.motions import MOTIONS
from contactmimic.retarget.pipeline import author

REPO = Path(__file__).resolve().parents[1]

OUT = REPO / "data" / "humoto_clips"


def snake(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def table(reports: dict[str, dict]) -> str:
    rows = [
        "| motion | file (+ far) | duration s | frames | object | target contact | Ref "
        "(mean target bodies in contact) | inflation m | far min clearance m | max "
        "penetration m | CoM supported |",
        "|---" * 11 + "|",
    ]
    for name, r in reports.items():
        far = f" + `{snake(name)}_far.npz`" if r["inflation_m"] is not None else ""
        pair = (
            f"{', '.join(b.replace('_link', '') for b in r['target_bodies'])} / "
            f"{', '.join(r['target_parts'])}"
        )
        infl = "-" if r["inflation_m"] is None else f"{r['inflation_m']:.2f}"
        clr = r.get("far_min_clearance_to_target_m")
        clr_s = "-" if clr is None else f"{clr:.3f}"
        rows.append(
            f"| {name} | `{snake(name)}.npz`{far} | {r['duration_s']:.1f} | {r['frames']} | "
            f"{r['object']} ({'fixed' if r['fixed'] else 'free'}) | {pair} | "
            f"{r['ref_target_bodies']:.2f} | {infl} | {clr_s} | "
            f"{max(r['max_penetration_m'], r.get('far_max_penetration_m', 0.0)):.3f} | "
            f"{100 * r['supported_fraction']:.0f}% |"
        )
    return "\n".join(rows)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("motions", nargs="*", default=list(MOTIONS))
    p.add_argument("--no-timelines", action="store_true")
    args = p.parse_args()
    report_path = OUT / "report.json"
    reports = json.loads(report_path.read_text()) if report_path.exists() else {}
    for name in args.motions:
        if name not in MOTIONS:
            print(
                f"error: unknown motion {name!r}; choose from {', '.join(MOTIONS)}", file=sys.stderr
            )
            return 2
        clips = author(MOTIONS[name]())
        base = snake(name)
        save_clip(clips.original, OUT / f"{base}.npz")
        if clips.far is not None:
            save_clip(clips.far, OUT / f"{base}_far.npz")
        if not args.no_timelines:
            from contactmimic.viewer.clip_media import plot_timeline

            plot_timeline(clips.original, OUT / "timelines" / f"{base}.png")
            if clips.far is not None:
                plot_timeline(clips.far, OUT / "timelines" / f"{base}_far.png")
        reports[name] = clips.report
        print(
            f"{name}: Ref {clips.report['ref_target_bodies']:.2f}, "
            f"penetration {clips.report['max_penetration_m']:.3f} m",
            flush=True,
        )
    ordered = {k: reports[k] for k in MOTIONS if k in reports}
    report_path.write_text(json.dumps(ordered, indent=2, default=float))
    readme = OUT / "README.md"
    text = readme.read_text() if readme.exists() else ""
    start, end = "<!-- clip-table -->", "<!-- /clip-table -->"
    block = f"{start}\n{table(ordered)}\n{end}"
    text = (
        (text.split(start)[0] + block + text.split(end)[1])
        if start in text
        else (text + "\n" + block + "\n")
    )
    readme.write_text(text)
    print(f"wrote {len(ordered)} motions to {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
