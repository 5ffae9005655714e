"""Regenerate the shipped clips: the ten authored motions (original + far variants), their
contact-label timelines and the table in data/humoto_clips/README.md.

    python tools/make_clips.py            # all ten motions (a few minutes on 2 CPU cores)
    python tools/make_clips.py Sit-And-Squat Pick-Up-Box
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from contactmimic.cli.args import Parser, summary
from contactmimic.motion.clip import save_clip
from contactmimic.motion.far_variants import EVAL_INFLATION_M, far_clip_stem
from contactmimic.retarget.motions import MOTIONS
from contactmimic.retarget.pipeline import author, far_key
from contactmimic.utils.progress import progress_bar

REPO = Path(__file__).resolve().parents[1]

OUT = REPO / "data" / "humoto_clips"


def snake(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def table(reports: dict[str, dict]) -> str:
    rows = [
        "| motion | file (+ far variants) | duration s | frames | object | target contact | "
        "Ref (mean bodies on the target part) | Ref of the target pairs | bodies on the "
        "target part (fraction of frames) | inflations cm | far min clearance m | max "
        "penetration m | CoM supported |",
        "|---" * 13 + "|",
    ]
    for name, r in reports.items():
        infl = r["inflations_m"]
        far = (f" + `{snake(name)}_far_{{{','.join(far_key(d)[:-2] for d in infl)}}}mm.npz`"
               if infl else "")
        pair = (
            f"{', '.join(short(b) for b in r['target_bodies'])} / "
            f"{', '.join(r['target_parts'])}"
        )
        bodies = ", ".join(f"{short(b)} {v:.2f}" for b, v in r["contact_fraction_per_body"].items())
        fars = [r["far"][far_key(d)] for d in infl]
        infl_s = " / ".join(f"{100 * d:g}" for d in infl) or "-"
        clr_s = " / ".join(f"{f['far_min_clearance_to_target_m']:.3f}" for f in fars) or "-"
        pen = max([r["max_penetration_m"]] + [f["far_max_penetration_m"] for f in fars])
        others = "".join(f" + {o} (fixed)" for o in r.get("objects", []) if o != r["object"])
        rows.append(
            f"| {name} | `{snake(name)}.npz`{far} | {r['duration_s']:.1f} | {r['frames']} | "
            f"{r['object']} ({'fixed' if r['fixed'] else 'free'}){others} | {pair} | "
            f"{r['ref_contact_bodies']:.2f} | {r['ref_target_bodies']:.2f} | {bodies} | "
            f"{infl_s} | {clr_s} | {pen:.3f} | {100 * r['supported_fraction']:.0f}% |"
        )
    return "\n".join(rows)


def short(body: str) -> str:
    return body.removesuffix("_link")


def main() -> int:
    p = Parser(description=summary(__doc__))
    p.add_argument("motions", nargs="*", default=list(MOTIONS))
    p.add_argument("--no-timelines", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args()
    unknown = [n for n in args.motions if n not in MOTIONS]
    if unknown:
        print(f"error: unknown motion {unknown[0]!r}; choose from {', '.join(MOTIONS)}",
              file=sys.stderr)
        return 2
    report_path = OUT / "report.json"
    reports = json.loads(report_path.read_text()) if report_path.exists() else {}
    bar = progress_bar(len(args.motions), "clips", unit="motion", quiet=args.quiet)
    for name in args.motions:
        bar.set_description(name)
        clips = author(MOTIONS[name]())
        base = snake(name)
        for stale in [*OUT.glob(f"{base}_far*.npz"), *OUT.glob(f"timelines/{base}_far*.png")]:
            stale.unlink()  # variants of an earlier set of inflations
        save_clip(clips.original, OUT / f"{base}.npz", quantize=True)
        for delta, far in clips.far.items():
            save_clip(far, OUT / f"{far_clip_stem(base, delta)}.npz", quantize=True)
        if not args.no_timelines:
            from contactmimic.viewer.clip_media import plot_timeline

            plot_timeline(clips.original, OUT / "timelines" / f"{base}.png")
            if EVAL_INFLATION_M in clips.far:  # the far labels differ only in the task pairs
                stem = far_clip_stem(base, EVAL_INFLATION_M)
                plot_timeline(clips.far[EVAL_INFLATION_M], OUT / "timelines" / f"{stem}.png")
        reports[name] = clips.report
        bar.write(f"{name}: Ref {clips.report['ref_contact_bodies']:.2f}, "
                  f"penetration {clips.report['max_penetration_m']:.3f} m")
        bar.update(1)
    bar.close()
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
