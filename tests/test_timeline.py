"""The label timeline: neighbouring bodies labelled at the same time stay two bars."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from contactmimic.motion.clip import load_clip
from contactmimic.retarget.labels import runs
from contactmimic.viewer.clip_media import TIMELINE_COLORS, plot_timeline

REPO = Path(__file__).resolve().parents[1]


def test_runs_by_hand() -> None:
    assert runs(np.array([0, 1, 1, 0, 1], dtype=bool)) == [(1, 2), (4, 1)]
    assert runs(np.zeros(3, dtype=bool)) == []


def test_neighbouring_rows_are_separate_bars(tmp_path: Path) -> None:
    import matplotlib.colors as mcolors
    import matplotlib.image as mimage

    clip = load_clip(REPO / "data" / "humoto_clips" / "sit_and_squat.npz")
    labels = np.zeros_like(clip.contact_labels)
    labels[:, 0:2, 0] = 1  # the first two bodies on the first part, all the time
    png = plot_timeline(dataclasses.replace(clip, contact_labels=labels), tmp_path / "t.png")
    image = mimage.imread(png)[..., :3]
    bar = np.array(mcolors.to_rgb(TIMELINE_COLORS[0]))
    column = image[:, image.shape[1] // 2]  # one column of pixels, top to bottom
    is_bar = np.abs(column - bar).max(-1) < 0.05
    assert len(runs(is_bar)) == 2  # two bars with background between, not one block
