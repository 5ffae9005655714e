"""The policy loader's checks and env settings, before any env is built (the loads
themselves run in tests/test_cli.py through cm-play, cm-eval and the shipping tool)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from contactmimic.errors import CheckpointError
from contactmimic.registry import get_task
from contactmimic.rl.policy_loader import (
    PlaySettings,
    env_cfg_for_run,
    latest_checkpoint,
    policy_file,
    read_run,
)


def _run_folder(tmp_path: Path, run_task: str, saved_task: str, iters: tuple[int, ...] = (0,)
                ) -> Path:
    """A run folder as cm-train leaves it: run.json and model_N.pt files (actor only)."""
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "run.json").write_text(json.dumps({"task": run_task, "num_envs": 2}))
    for it in iters:
        torch.save({"actor_state_dict": {}, "iter": it, "infos": {"task": saved_task}},
                   folder / f"model_{it}.pt")
    return folder


def test_read_run_returns_the_record_of_a_checkpoint_of_its_task(tmp_path: Path) -> None:
    folder = _run_folder(tmp_path, "Sit-And-Squat", "Sit-And-Squat")
    assert read_run(folder / "model_0.pt") == {"task": "Sit-And-Squat", "num_envs": 2}


def test_missing_files_are_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError,
                       match=r"--resume .*model_7\.pt not found: no such checkpoint file"):
        read_run(tmp_path / "model_7.pt", flag="--resume")
    torch.save({"actor_state_dict": {}, "iter": 0}, tmp_path / "model_0.pt")
    with pytest.raises(CheckpointError, match=r"no run\.json beside it"):
        read_run(tmp_path / "model_0.pt")
    (tmp_path / "run.json").write_text("{not json")
    with pytest.raises(CheckpointError, match=r"run\.json is not readable JSON"):
        read_run(tmp_path / "model_0.pt")
    with pytest.raises(CheckpointError, match=r"no such folder"):
        policy_file(None, str(tmp_path / "nowhere"))


def test_a_checkpoint_of_another_task_is_refused(tmp_path: Path) -> None:
    folder = _run_folder(tmp_path, "Sit-And-Squat-Keypoint-Only", "Sit-And-Squat")
    with pytest.raises(CheckpointError,
                       match="trained on task Sit-And-Squat, not Sit-And-Squat-Keypoint-Only"):
        read_run(folder / "model_0.pt")


def test_latest_checkpoint_is_the_highest_iteration_or_the_shipped_policy(tmp_path: Path
                                                                          ) -> None:
    folder = _run_folder(tmp_path, "Sit-And-Squat", "Sit-And-Squat", iters=(2, 10, 9))
    assert latest_checkpoint(folder) == folder / "model_10.pt"
    (folder / "policy.pt").write_bytes(b"")
    assert latest_checkpoint(folder) == folder / "policy.pt"
    assert latest_checkpoint(tmp_path) is None


def test_play_settings_change_only_what_they_name() -> None:
    spec = get_task("Sit-And-Squat")
    trained = env_cfg_for_run(spec, {"task": spec.name, "contacts_per_world": 321})
    assert trained.sim.contacts_per_world == 321
    assert any(e.mode == "interval" for e in trained.events.values())  # pushes in training
    played = env_cfg_for_run(spec, {"task": spec.name, "contacts_per_world": 321},
                             PlaySettings(terminations=False, obs_noise=False, seed=7))
    assert played.sim.contacts_per_world == 321 and played.seed == 7
    assert all(e.mode != "interval" for e in played.events.values())
    assert all(t.time_out for t in played.terminations.values())
    assert set(played.terminations) < set(trained.terminations)
    assert not any(g.enable_corruption for g in played.observations.values())
    assert any(g.enable_corruption for g in trained.observations.values())
