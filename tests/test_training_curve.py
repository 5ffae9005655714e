"""A run's curve from its tensorboard events (``eval/training_curve.py``) and the
``curve.md`` a shipped policy carries: rows every 100 iterations up to the shipped
checkpoint, under a line saying what was shipped."""

from __future__ import annotations

from pathlib import Path

from torch.utils.tensorboard import SummaryWriter

from contactmimic.eval.training_curve import run_curve
from contactmimic.rl.ship import write_curve


def _run_with_events(folder: Path, iterations: int) -> Path:
    writer = SummaryWriter(log_dir=str(folder))
    for it in range(iterations):
        writer.add_scalar("Train/mean_reward", 0.01 * it, it)
        writer.add_scalar("Train/mean_episode_length", 10.0 + it, it)
    writer.close()
    return folder


def test_the_curve_stops_at_the_shipped_iteration(tmp_path: Path) -> None:
    run_dir = _run_with_events(tmp_path / "run", 311)  # iterations 0..310 logged
    whole, _ = run_curve(run_dir, every=100)
    assert [ln.split(" | ")[0] for ln in whole.splitlines()[2:]] == [
        "| 0", "| 100", "| 200", "| 300", "| 310"]
    shipped, series = run_curve(run_dir, every=100, last=300)
    rows = shipped.splitlines()[2:]
    assert [ln.split(" | ")[0] for ln in rows] == ["| 0", "| 100", "| 200", "| 300"]
    assert rows[-1] == "| 300 | 3.000 | 310.000 |"  # reward 0.01 * 300, length 10 + 300
    assert max(s for s, _ in series["Train/mean_reward"]) == 300

    run = {"task": "Sit-And-Squat", "iterations": 301, "checkpoint": "model_300.pt",
           "max_iterations": 500, "num_envs": 64, "device": "cpu", "interrupted": "SIGTERM"}
    write_curve(run_dir, tmp_path / "curve.md", run)
    text = (tmp_path / "curve.md").read_text()
    assert text.startswith("# Sit-And-Squat: training curve\n\n`model_300.pt`: 301 PPO "
                           "iterations of the 500 asked for (64 envs on cpu, stopped by "
                           "SIGTERM); the rows stop at the shipped iteration.\n\n")
    assert text.endswith(shipped)
