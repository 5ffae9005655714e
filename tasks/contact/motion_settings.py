"""The contact family's motions as data: the per-motion settings, the four variants, the
paths of a shipped clip and of its far variants, and the name of a motion of a clip. Plain
Python: the env recipe (``config/g1/env_cfg.py``) reads these, and ``settings.py``, which
registers the motions' tasks, gives them to the motion modules, so neither imports the
other."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from contactmimic.motion.far_variants import FAR_INFLATIONS_M, far_clip_stem

Variant = Literal["full", "keypoint_only", "no_aug", "onboard"]


@dataclass(frozen=True)
class MotionSettings:
    """Per-motion settings (paper table: per-motion training settings)."""

    name: str
    clip: str
    far_clip: str | tuple[str, ...] | None
    """The far (inflated-geometry) clip, or its variants (``far_clips(stem)``: one per
    inflation; each far episode draws one); None: no far keypoints."""
    mode: Literal["balanced", "tp_fp"]
    p_remove: float = 0.3
    p_flip: float = 0.2
    p_far: float = 0.3
    """Probability of the far (inflated-geometry) keypoints; the paper gives none, ours."""
    key_joint: str = "waist_pitch_joint"
    """The joint whose torque the evaluation reports (cm-eval)."""
    stand_ratio: float = 0.2
    """Share of the episodes standing still at frame 0 in the scene (the authors' release;
    every variant, baselines included: it is not a label augmentation)."""


VARIANTS: dict[str, tuple[Variant, str]] = {
    "": ("full", "ContactMimic"),
    "-Keypoint-Only": (
        "keypoint_only",
        "BeyondMimic baseline: no contact obs/rewards, contact clip only",
    ),
    "-No-Aug": ("no_aug", "ablation: contact obs/rewards, no augmentation"),
    "-Onboard": ("onboard", "ContactMimic, actor on onboard sensing only (no motion capture)"),
}


def motion_name(metadata_name: str | None, path: Path, taken: Sequence[str]) -> str:
    """The name of the motion of clip ``path`` among the motions ``taken`` already: its
    metadata's name, else its file stem; the stem, then the path, where that is taken."""
    name = str(metadata_name or path.stem)
    if name in taken:
        name = path.stem if path.stem not in taken else str(path)
    return name


def clip_path(stem: str) -> str:
    return f"data/humoto_clips/{stem}.npz"


def far_clips(stem: str, inflations_m: tuple[float, ...] = FAR_INFLATIONS_M) -> tuple[str, ...]:
    """The far variants of shipped clip ``stem``: ``<stem>_far_<mm>mm`` per inflation."""
    return tuple(clip_path(far_clip_stem(stem, d)) for d in inflations_m)
