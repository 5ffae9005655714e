"""The maintenance tools: tools/fingerprint_tasks.py (two runs agree, a planted change in a
task is found by --compare), tools/summarize_run.py (a run folder's curve, pieces and
series) and tools/make_clips.py (one motion regenerated equals its shipped clip and report).
Each runs in this process, on few worlds and steps."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import shutil
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

REPO = Path(__file__).resolve().parents[1]
TASK = "Track-Stand-Squat"


def tool(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, REPO / "tools" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_main(monkeypatch: pytest.MonkeyPatch, module: ModuleType, *args: str) -> Any:
    monkeypatch.setattr(sys, "argv", [f"{module.__name__}.py", *args])
    return module.main()


def test_fingerprints_repeat_and_a_planted_change_is_found(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fp = tool("fingerprint_tasks")
    small = ("--tasks", TASK, "--num-envs", "2", "--steps", "3")
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    run_main(monkeypatch, fp, *small, "--out", str(first))
    run_main(monkeypatch, fp, *small, "--compare", str(first), "--out", str(second))
    assert f"{TASK}: identical" in capsys.readouterr().out
    before = json.loads(first.read_text())
    assert before == json.loads(second.read_text())
    assert set(before[TASK]) >= {"obs/actor", "obs/critic", "reward", "done", "joint_state"}
    assert before[fp.META] == {"physics": "mujoco-warp"}

    spec = fp.get_task(TASK)

    def heavier_reward(**options: Any) -> Any:  # the planted change: one reward weight
        cfg = spec.env_cfg(**options)
        term = next(iter(cfg.rewards.values()))
        term.weight *= 2.0
        return cfg

    monkeypatch.setattr(fp, "get_task", lambda name: dataclasses.replace(
        spec, env_cfg=heavier_reward))
    with pytest.raises(SystemExit, match=r"1 task\(s\) differ"):
        run_main(monkeypatch, fp, *small, "--compare", str(first))
    assert f"{TASK}: differs in reward\n" in capsys.readouterr().out  # the rewards alone


def test_summarize_run_shows_the_curve_pieces_and_series(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    summarize = tool("summarize_run")
    run_dir = tmp_path / "run"
    writer = SummaryWriter(log_dir=str(run_dir))
    for it in range(7):
        writer.add_scalar("Train/mean_reward", 0.5 * it, it)
        writer.add_scalar("Perf/total_fps", 1000.0, it)
    writer.close()
    pieces = [{"piece": 1, "from_iteration": 0, "iterations": 4, "host": "a", "card": "H100",
               "num_envs": 8, "commit": "abc1234", "wall_time_s": 120.0},
              {"piece": 2, "from_iteration": 4, "iterations": 7, "host": "b", "card": "H200",
               "num_envs": 8, "commit": "abc1234", "wall_time_s": 60.0, "resume": "x.pt"}]
    (run_dir / "run.json").write_text(json.dumps({"task": TASK, "pieces": pieces}))
    series = tmp_path / "series.json"
    assert run_main(monkeypatch, summarize, str(run_dir), "--every", "3", "--json",
                    str(series)) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert rows[:3] == ["| 0 | 0.000 | 1000.000 |", "| 3 | 1.500 | 1000.000 |",
                        "| 6 | 3.000 | 1000.000 |"]  # tags in DEFAULT_TAGS order, every 3
    assert "Trained in 2 pieces" in out
    assert "| 1 | 0 -> 4 | a | H100 | 8 |" in out and "| 2 | 4 -> 7 | b | H200 | 8 |" in out
    assert json.loads(series.read_text())["Train/mean_reward"][-1] == [6, 3.0]


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # numpy 2-D cross in the pipeline
def test_make_clips_regenerates_a_shipped_clip(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Sit-And-Squat (no far variants) authored again into a copy of data/humoto_clips:
    the same arrays, the same report and the same README table as shipped."""
    make_clips = tool("make_clips")
    shipped = REPO / "data" / "humoto_clips"
    out = tmp_path / "clips"
    out.mkdir()
    for name in ("report.json", "README.md"):
        shutil.copy(shipped / name, out / name)
    monkeypatch.setattr(make_clips, "OUT", out)
    assert run_main(monkeypatch, make_clips, "Sit-And-Squat", "--no-timelines", "--quiet") == 0
    with np.load(shipped / "sit_and_squat.npz") as want, np.load(out / "sit_and_squat.npz") as got:
        assert sorted(want.files) == sorted(got.files)
        for key in want.files:
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    report = json.loads((out / "report.json").read_text())
    want_report = json.loads((shipped / "report.json").read_text())
    assert _leaves(report).keys() == _leaves(want_report).keys()
    for key, value in _leaves(want_report).items():  # the same numbers, to float noise
        got = _leaves(report)[key]
        if isinstance(value, float):
            assert got == pytest.approx(value, rel=1e-6, abs=1e-9), key
        else:
            assert got == value, key
    assert (out / "README.md").read_text() == (shipped / "README.md").read_text()
    assert run_main(monkeypatch, make_clips, "No-Such-Motion") == 2


def _leaves(tree: object, prefix: str = "") -> dict[str, object]:
    """A JSON tree's leaves by their path (``a/b/0``)."""
    if isinstance(tree, dict):
        items = tree.items()
    elif isinstance(tree, list):
        items = enumerate(tree)
    else:
        return {prefix: tree}
    out: dict[str, object] = {}
    for k, v in items:
        out.update(_leaves(v, f"{prefix}/{k}"))
    return out


def test_bench_mjlab_answers_in_one_line_without_mjlab_and_checks_the_clip() -> None:
    """tools/bench_mjlab.py runs in mjlab's own environment: here (no mjlab) it says so in one
    line; the shipped clip it follows is in the order of the G1 model both stacks load."""
    import subprocess

    tool = REPO / "tools" / "bench_mjlab.py"
    if importlib.util.find_spec("mjlab") is None:
        out = subprocess.run([sys.executable, str(tool), "--device", "cpu"],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 2 and out.stdout == ""
        assert out.stderr.strip().splitlines() == [
            "bench_mjlab: mjlab is not installed in this environment: pip install mjlab==1.6.0 "
            "in an environment of its own (it pins mujoco ~=3.11 and rsl-rl-lib 5.4.2)"]
    import mujoco

    clip = np.load(REPO / "data" / "humoto_clips" / "stand_squat.npz")
    model = mujoco.MjModel.from_xml_path(str(REPO / "robots" / "g1" / "g1.xml"))
    assert list(clip["body_names"]) == [model.body(i).name for i in range(1, model.nbody)]
    assert list(clip["joint_names"]) == [model.joint(i).name for i in range(1, model.njnt)]
    assert float(clip["fps"]) == 50.0


def test_label_off_depth_of_the_shipped_policy() -> None:
    """tools/label_off_depth.py on the shipped Sit-And-Squat policy (6 worlds, whole clip):
    the removed set touches nothing (the chair is gone), the label-on set sits on it, and
    every set's root follows the reference's height within a few centimetres."""
    import subprocess

    out = subprocess.run(
        [sys.executable, str(REPO / "tools" / "label_off_depth.py"), "--policy",
         str(REPO / "policies" / "Sit-And-Squat"), "--worlds", "6"],
        capture_output=True, text=True, timeout=600, cwd=REPO)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = {line.split("|")[1].strip(): line.split("|")[2:4]
            for line in out.stdout.splitlines()
            if line.startswith("| ") and not line.startswith("| set ")}
    assert set(rows) == {"near + off (object there)", "removed (no object)", "near + on"}
    touching = {name: float(cells[1]) for name, cells in rows.items()}
    assert touching["removed (no object)"] == 0.0
    assert touching["near + on"] > 1.0
    for cells in rows.values():
        assert abs(float(cells[0].split()[0])) < 5.0  # mean root offset, cm
    bad = subprocess.run([sys.executable, str(REPO / "tools" / "label_off_depth.py"),
                          "--policy", "policies/Sit-And-Squat", "--worlds", "4"],
                         capture_output=True, text=True, timeout=120, cwd=REPO)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "error: --worlds 4: pass a multiple of 3 (a third of the worlds per set)"]
