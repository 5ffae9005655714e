"""The command-line tools as a user runs them (subprocesses, CPU, the real simulator)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path | None = None, timeout: float = 900) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    env.setdefault("MUJOCO_GL", "egl")
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd or REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def test_list_shows_registered_tasks() -> None:
    proc = run("contactmimic.cli.train", "--list")
    assert proc.returncode == 0, proc.stderr
    assert "Track-Stand-Squat" in proc.stdout


def test_unknown_task_is_one_clear_line() -> None:
    line = one_error_line(run("contactmimic.cli.train", "--task", "Track-Stand-Sqat"))
    assert "unknown task 'Track-Stand-Sqat'" in line
    assert "Track-Stand-Squat" in line and "cm-train --list" in line


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="needs a machine without GPU")
def test_missing_gpu_is_one_clear_line() -> None:
    line = one_error_line(run("contactmimic.cli.train", "--device", "cuda"))
    assert "no CUDA GPU" in line and "--device cpu" in line


def test_resume_missing_checkpoint_is_one_clear_line(tmp_path: Path) -> None:
    line = one_error_line(run("contactmimic.cli.train", "--resume", str(tmp_path / "x.pt")))
    assert "no such checkpoint" in line


def test_play_missing_checkpoint_is_one_clear_line(tmp_path: Path) -> None:
    line = one_error_line(run("contactmimic.cli.play", "--checkpoint",
                              str(tmp_path / "model_9.pt")))
    assert "not found" in line


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log_dir = tmp_path_factory.mktemp("runs")
    proc = run("contactmimic.cli.train", "--task", "Track-Stand-Squat", "--num-envs", "4",
               "--max-iterations", "2", "--device", "cpu", "--log-dir", str(log_dir),
               "--run-name", "ci")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    progress = [ln for ln in proc.stdout.splitlines() if ln.startswith("it ")]
    assert len(progress) == 2 and "steps/s" in progress[0] and "ETA" in progress[0]
    (run_dir,) = (log_dir / "track_stand_squat").iterdir()
    return run_dir


def test_train_writes_checkpoint_events_and_config(trained_run: Path) -> None:
    assert (trained_run / "model_1.pt").is_file()
    assert list(trained_run.glob("events.out.tfevents.*"))
    meta = json.loads((trained_run / "run.json").read_text())
    assert meta["task"] == "Track-Stand-Squat" and meta["num_envs"] == 4
    env_cfg = json.loads((trained_run / "env_cfg.json").read_text())
    assert env_cfg["rewards"]["motion_body_pos"]["weight"] == 1.0


def test_play_writes_video_and_onnx(trained_run: Path, tmp_path: Path) -> None:
    import imageio.v2 as imageio
    import onnx

    video, policy = tmp_path / "v.mp4", tmp_path / "policy.onnx"
    proc = run("contactmimic.cli.play", "--checkpoint", str(trained_run / "model_1.pt"),
               "--device", "cpu", "--num-envs", "1", "--steps", "20", "--video", str(video),
               "--export-onnx", str(policy))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    frames = [frame for frame in imageio.get_reader(str(video))]  # list() fails: len is inf
    assert len(frames) == 20 and frames[0].shape == (480, 640, 3)
    assert frames[10].std() > 5.0  # a rendered scene, not a blank frame
    model = onnx.load(str(policy))
    onnx.checker.check_model(model)
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["joint_names"].split(",")[0] == "left_hip_pitch_joint"
    assert len(json.loads(meta["kp"])) == 29
    layout = json.loads(meta["observation_layout"])
    assert sum(w for _, w in layout) == model.graph.input[0].type.tensor_type.shape.dim[1].dim_value
