"""Checkpoint faults: truncated, foreign and missing checkpoints given to cm-train --resume,
cm-play and cm-eval end in one error line naming the mismatch, before anything is built or
written; saves are atomic; a stop request (a real SIGINT) saves the last finished iteration.

The CLIs' ``main`` runs in this process through ``run_cli`` (the error paths stop before
the heavy work, and a subprocess costs ~15 s of imports here); test_cli.py runs them as
subprocesses. Uses the session-wide ``tracking_env`` for the runner."""

from __future__ import annotations

import importlib
import json
import os
import signal
import sys
from pathlib import Path

import pytest
import torch

from contactmimic.cli.common import run_cli
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import CheckpointError
from contactmimic.registry import get_task
from contactmimic.rl import runner as runner_module
from contactmimic.rl.runner import RESUME_FILE, ContactMimicRunner, atomic_save

TASK = "Track-Stand-Squat"
CLIS = {"train": ("--resume",), "play": ("--checkpoint",), "eval": ("--checkpoint",)}


def make_runner(env: ManagerBasedRLEnv, log_dir: Path | None = None,
                steps: int = 24) -> ContactMimicRunner:
    cfg = get_task(TASK).runner_cfg().to_rsl_rl()
    cfg["num_steps_per_env"] = steps
    runner = ContactMimicRunner(env, cfg, log_dir=None if log_dir is None else str(log_dir),
                                device="cpu")
    runner.task_name = TASK
    return runner


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory, tracking_env: ManagerBasedRLEnv) -> Path:
    """A run folder as cm-train leaves it: run.json, model_0.pt and resume.pt."""
    folder = tmp_path_factory.mktemp("run")
    make_runner(tracking_env).save(str(folder / "model_0.pt"))
    (folder / "run.json").write_text(json.dumps({"task": TASK, "num_envs": 4}))
    return folder


def cli_error(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
              tool: str, ckpt: Path) -> str:
    """Run ``cm-<tool>`` on ``ckpt``; its one ``error:`` line (exit code 2), given before
    any env is built."""
    module = importlib.import_module(f"contactmimic.cli.{tool}")

    def no_env(*args: object, **kwargs: object) -> None:
        raise AssertionError("the env was built before the checkpoint was checked")

    monkeypatch.setattr(ManagerBasedRLEnv, "__init__", no_env)
    monkeypatch.setattr(sys, "argv", [f"cm-{tool}", *CLIS[tool], str(ckpt), "--device", "cpu"])
    capsys.readouterr()
    code = run_cli(module.main)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def folder_state(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def copy_run(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for name, data in folder_state(src).items():
        (dst / name).write_bytes(data)
    return dst


@pytest.mark.parametrize("tool", list(CLIS))
def test_truncated_checkpoint_is_one_line_and_keeps_the_run(
    tool: str, run_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder = copy_run(run_dir, tmp_path / "run")
    data = (folder / "model_0.pt").read_bytes()
    (folder / "model_1.pt").write_bytes(data[: len(data) // 2])  # a copy cut off halfway
    before = folder_state(folder)
    line = cli_error(monkeypatch, capsys, tool, folder / "model_1.pt")
    assert "model_1.pt is not a readable checkpoint" in line and "truncated" in line
    # our words first; the library's message comes after them whole, ending the line
    ours, _, theirs = line.partition(" (torch said: ")
    assert "pass a model_N.pt or resume.pt" in ours and theirs.endswith(")")
    try:
        torch.load(folder / "model_1.pt", weights_only=False)
    except Exception as exc:  # what torch says, every word of it
        words = " ".join(ln.strip() for ln in str(exc).splitlines() if ln.strip())
        assert theirs == f"{type(exc).__name__}: {words})"
    assert folder_state(folder) == before  # nothing rewritten, resume.pt still loads
    assert torch.load(folder / RESUME_FILE, weights_only=False)["iter"] == 0


@pytest.mark.parametrize("tool", list(CLIS))
def test_checkpoint_of_another_task_is_one_line(
    tool: str, run_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder = copy_run(run_dir, tmp_path / "run")
    state = torch.load(folder / "model_0.pt", weights_only=False)
    state["infos"]["task"] = "Sit-And-Squat"  # dropped into this run from another one
    torch.save(state, folder / "model_5.pt")
    before = folder_state(folder)
    line = cli_error(monkeypatch, capsys, tool, folder / "model_5.pt")
    assert "was trained on task Sit-And-Squat, not Track-Stand-Squat" in line
    assert folder_state(folder) == before


def test_missing_checkpoint_is_one_line_for_eval(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    line = cli_error(monkeypatch, capsys, "eval", tmp_path / "model_3.pt")
    assert "model_3.pt not found" in line


def test_other_observation_layout_names_the_term(
    run_dir: Path, tmp_path: Path, tracking_env: ManagerBasedRLEnv,
) -> None:
    state = torch.load(run_dir / "model_0.pt", weights_only=False)
    layout = state["infos"]["observation_layout"]
    assert layout["actor"][0] == ["command", 58]
    layout["actor"][1] = ["object_pos_b", 3]  # another task's term in the same slot
    torch.save(state, tmp_path / "other_layout.pt")
    runner = make_runner(tracking_env)
    with pytest.raises(CheckpointError) as info:
        runner.load(str(tmp_path / "other_layout.pt"))
    msg = str(info.value)
    assert "\n" not in msg
    assert ("actor term 1 is object_pos_b (3) in the checkpoint but motion_anchor_pos_b (3) "
            "in this task") in msg
    # a checkpoint without a saved layout: the networks' shapes name the mismatch
    del state["infos"]["observation_layout"]
    weight = next(k for k in state["actor_state_dict"] if k.endswith("weight"))
    w = state["actor_state_dict"][weight]
    state["actor_state_dict"][weight] = torch.zeros(w.shape[0], w.shape[1] + 7)
    torch.save(state, tmp_path / "other_width.pt")
    with pytest.raises(CheckpointError) as info:
        runner.load(str(tmp_path / "other_width.pt"))
    msg = str(info.value)
    assert "\n" not in msg and f"size mismatch for {weight}" in msg


def test_save_killed_midway_leaves_the_previous_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    path = tmp_path / "model_7.pt"
    atomic_save({"iter": 7, "actor_state_dict": {}}, path)
    real_save = torch.save

    def dies_halfway(obj: object, f: str) -> None:
        real_save(obj, f)
        with open(f, "r+b") as fh:  # half written when the process is stopped
            fh.truncate(os.path.getsize(f) // 2)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner_module.torch, "save", dies_halfway)
    with pytest.raises(KeyboardInterrupt):
        atomic_save({"iter": 8, "actor_state_dict": {}}, path)
    monkeypatch.undo()
    assert torch.load(path, weights_only=False)["iter"] == 7
    assert [p.name for p in tmp_path.iterdir()] == ["model_7.pt"]  # no temporary left


def test_sigint_stops_learning_and_saves_the_last_iteration(
    tmp_path: Path, tracking_env: ManagerBasedRLEnv,
) -> None:
    """A real SIGINT during the second rollout: the handler cm-train installs asks the
    runner to stop; the rollout is dropped and iteration 0 is saved, loadable."""
    from contactmimic.cli.train import stop_on_signals

    env = tracking_env
    runner = make_runner(env, tmp_path, steps=2)
    step, steps = env.step, []

    def step_then_signal(actions: torch.Tensor):  # type: ignore[no-untyped-def]
        steps.append(1)
        if len(steps) == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return step(actions)

    env.step = step_then_signal  # type: ignore[method-assign]
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN when the suite runs in the background
    try:
        with stop_on_signals(runner):
            runner.learn(num_learning_iterations=5)
    finally:
        del env.step
        env.reset()
    assert signal.getsignal(signal.SIGINT) is before  # put back
    assert len(steps) == 3 and runner.stop_reason == "SIGINT"
    assert runner.stopped_checkpoint == tmp_path / "model_0.pt"
    saved = runner_module.read_checkpoint(tmp_path / "model_0.pt")
    assert saved["iter"] == 0 and saved["infos"]["task"] == TASK
    assert runner_module.read_checkpoint(tmp_path / RESUME_FILE)["iter"] == 0


def test_resume_restores_the_sampling_state(tmp_path: Path,
                                            tracking_env: ManagerBasedRLEnv) -> None:
    """A checkpoint keeps the motion command's failure counts per clip bin and loading it
    puts them back; a checkpoint that keeps the counts alone (``adaptive_sampling``: term
    name -> counts) loads too, and counts of another shape are left as they are."""
    env = tracking_env
    cmd = env.command_manager.get_term("motion")
    before = cmd.bin_failed_count.clone()
    try:
        counts = torch.rand_like(before)
        cmd.bin_failed_count.copy_(counts)
        make_runner(env, tmp_path).save(str(tmp_path / "model_3.pt"))
        saved = runner_module.read_checkpoint(tmp_path / RESUME_FILE)
        assert torch.equal(saved["infos"]["sampling_state"]["motion"]["bin_failed_count"],
                           counts)
        cmd.bin_failed_count.zero_()
        make_runner(env).load(str(tmp_path / RESUME_FILE))
        assert torch.equal(cmd.bin_failed_count, counts)

        counts_only = dict(saved)
        infos = {k: v for k, v in saved["infos"].items() if k != "sampling_state"}
        counts_only["infos"] = {**infos, "adaptive_sampling": {"motion": counts * 2}}
        torch.save(counts_only, tmp_path / "counts_only.pt")
        make_runner(env).load(str(tmp_path / "counts_only.pt"))
        assert torch.equal(cmd.bin_failed_count, counts * 2)

        counts_only["infos"]["adaptive_sampling"] = {"motion": torch.ones(3)}
        torch.save(counts_only, tmp_path / "other_clip.pt")
        make_runner(env).load(str(tmp_path / "other_clip.pt"))
        assert torch.equal(cmd.bin_failed_count, counts * 2)
    finally:
        cmd.bin_failed_count.copy_(before)
