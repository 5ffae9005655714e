"""Names of the far (inflated-geometry) variants of a contact clip.

A motion ``<stem>.npz`` has one far clip per inflation of its target parts, written beside
it as ``<stem>_far_<mm>mm.npz`` (the inflation in whole millimetres: ``_far_50mm``,
``_far_75mm``, ``_far_100mm`` for the paper's 5 / 7.5 / 10 cm), so file names carry no
decimal point and sort by inflation.
"""

from __future__ import annotations

from pathlib import Path

FAR_INFLATIONS_M: tuple[float, ...] = (0.05, 0.075, 0.10)
"""The shipped far variants: the ends and the middle of the paper's 5-10 cm range."""

EVAL_INFLATION_M = 0.075
"""The far variant evaluation and the viewer use (the middle one), so results stay
comparable between runs whatever variants training drew."""


def far_clip_stem(stem: str, inflation_m: float) -> str:
    """``<stem>_far_<mm>mm``: the far variant of clip ``stem`` at ``inflation_m`` metres."""
    return f"{stem}_far_{round(inflation_m * 1000)}mm"


def far_clip_paths(clip_path: str | Path,
                   inflations_m: tuple[float, ...] = FAR_INFLATIONS_M) -> list[Path]:
    """The far variants beside ``clip_path`` that exist, in the order of ``inflations_m``."""
    path = Path(clip_path)
    out = [path.with_name(far_clip_stem(path.stem, d) + path.suffix) for d in inflations_m]
    return [p for p in out if p.is_file()]


def far_variant_paths(clip_path: str | Path, metadata: dict) -> list[Path]:
    """The far variants of a clip, by inflation: those its metadata lists
    (``far_variants``, written by the HUMOTO importer; they may be missing on disk), else
    the ``far_clip_stem`` files beside it that exist."""
    path = Path(clip_path)
    listed = dict(metadata.get("far_variants") or {})
    if listed:
        return [path.parent / listed[key] for key in sorted(listed, key=float)]
    return far_clip_paths(path)
