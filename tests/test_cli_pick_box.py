"""cm-play and cm-eval on the two-entity task (table and free box), as a user runs them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_cli import run, train_run


@pytest.fixture(scope="module")
def pick_box_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return train_run(tmp_path_factory.mktemp("pick_box_runs"), "Pick-Box-From-Table", 1)


def test_pick_box_from_table_plays_and_evaluates(pick_box_run: Path, tmp_path: Path) -> None:
    """The two-entity task as a user runs it: a video of the clip from its first frame (the
    box standing on the table there: tests/test_playback.py), the far keypoints and the
    removed objects, and an evaluation that reports the free box's displacement."""
    import imageio.v2 as imageio

    ckpt = str(pick_box_run / "model_0.pt")
    video = tmp_path / "pick.mp4"
    proc = run("contactmimic.cli.play", "--checkpoint", ckpt, "--device", "cpu", "--steps",
               "10", "--video", str(video))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    frames = [frame for frame in imageio.get_reader(str(video))]
    assert len(frames) == 10 and frames[0].std() > 5.0
    for extra in (["--keypoints", "far"], ["--remove-object"], ["--augment"]):
        proc = run("contactmimic.cli.play", "--checkpoint", ckpt, "--device", "cpu",
                   "--steps", "3", *extra)
        assert proc.returncode == 0, [*extra, proc.stderr[-2000:]]
    out = tmp_path / "eval"
    proc = run("contactmimic.cli.eval", "--checkpoint", ckpt, "--episodes", "2", "--max-steps",
               "10", "--device", "cpu", "--out", str(out))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads((out / "results.json").read_text())
    for metrics in result["sets"].values():  # 0.2 s from the clip's first frame, untouched
        assert metrics["contact_bodies"]["mean"] == 0.0  # the hands not yet at the box
        assert 0.0 < metrics["object_displacement_m"]["mean"] < 0.005  # at rest on the table
        assert 0.1 < metrics["mpjpe_cm"]["mean"] < 5.0  # measured: 1.0-1.1 cm
