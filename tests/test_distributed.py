"""cm-train --distributed under torchrun: 2 processes on the CPU with the gloo backend.

``tests/dist_probe.py`` runs cm-train unchanged and saves each rank's actor parameters
before and after ``learn`` (the parameters after loading, on a resumed run), its env step
count, seed and observations.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from test_cli import one_error_line, run

from contactmimic.rl.distributed import TORCHRUN_VARS, torchrun_command

REPO = Path(__file__).resolve().parents[1]
PROBE = REPO / "tests" / "dist_probe.py"
STEPS_PER_ITERATION = 24  # the task's num_steps_per_env


def torchrun(probe_dir: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PROBE_DIR=str(probe_dir))
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    probe_dir.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node=2",
         str(PROBE), "--distributed", "--device", "cpu", *args],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def ranks(probe_dir: Path) -> tuple[dict, dict]:
    r0, r1 = (torch.load(probe_dir / f"rank{r}.pt", weights_only=False) for r in (0, 1))
    return r0, r1


def same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def dist_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    root = tmp_path_factory.mktemp("dist")
    proc = torchrun(root / "probe", "--task", "Track-Stand-Squat", "--num-envs", "2",
                    "--max-iterations", "1", "--log-dir", str(root / "logs"))
    return root / "logs", root / "probe", proc.stdout


def test_both_ranks_step_their_own_worlds(dist_run: tuple[Path, Path, str]) -> None:
    _, probe, _ = dist_run
    r0, r1 = ranks(probe)
    assert (r0["rank"], r1["rank"]) == (0, 1) and r0["device"] == r1["device"] == "cpu"
    assert r0["steps"] == r1["steps"] == STEPS_PER_ITERATION
    assert (r0["seed"], r1["seed"]) == (0, 1)  # seed + rank
    assert not same(r0["obs"], r1["obs"])  # different worlds, not copies
    assert not same(r0["before"], r1["before"])  # so the start needs the broadcast


def test_parameters_identical_across_ranks_after_an_update(
        dist_run: tuple[Path, Path, str]) -> None:
    logs, probe, _ = dist_run
    r0, r1 = ranks(probe)
    assert not same(r0["before"], r0["after"])  # the update changed the policy
    assert same(r0["after"], r1["after"])
    (run_dir,) = (logs / "track_stand_squat").iterdir()
    saved = torch.load(run_dir / "model_0.pt", weights_only=False)
    assert same({k: v.cpu() for k, v in saved["actor_state_dict"].items()}, r1["after"])


def test_only_rank_zero_writes_the_run_folder(dist_run: tuple[Path, Path, str]) -> None:
    logs, _, stdout = dist_run
    assert [p.name for p in logs.iterdir()] == ["track_stand_squat"]
    (run_dir,) = (logs / "track_stand_squat").iterdir()
    assert len(list(run_dir.glob("events.out.tfevents.*"))) == 1
    assert sorted(p.name for p in run_dir.glob("*.pt")) == ["model_0.pt", "resume.pt"]
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["distributed"] == {"world_size": 2, "backend": "gloo", "seeds": "seed + rank"}
    assert meta["iterations"] == 1
    assert len([ln for ln in stdout.splitlines() if ln.startswith("it ")]) == 1
    assert stdout.count("run folder") == 1 and "rank 1 of 2" in stdout


def test_resume_loads_the_checkpoint_on_every_rank(
        dist_run: tuple[Path, Path, str], tmp_path: Path) -> None:
    logs, _, _ = dist_run
    (run_dir,) = (logs / "track_stand_squat").iterdir()
    saved = torch.load(run_dir / "resume.pt", weights_only=False)
    proc = torchrun(tmp_path, "--resume", str(run_dir / "resume.pt"), "--max-iterations", "2")
    r0, r1 = ranks(tmp_path)
    loaded = {k: v.cpu() for k, v in saved["actor_state_dict"].items()}
    assert same(r0["before"], loaded) and same(r1["before"], loaded)
    assert same(r0["after"], r1["after"]) and r0["iteration"] == r1["iteration"] == 1
    assert [ln.split("|")[0].split()[1] for ln in proc.stdout.splitlines()
            if ln.startswith("it ")] == ["2/2"]
    assert (run_dir / "model_1.pt").is_file()
    assert len(list(logs.glob("*/*"))) == 1  # still the one run folder
    pieces = json.loads((run_dir / "run.json").read_text())["pieces"]
    assert pieces[-1]["world_size"] == 2


def test_distributed_without_torchrun_is_one_clear_line(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in TORCHRUN_VARS:
        monkeypatch.delenv(name, raising=False)
    line = one_error_line(run("contactmimic.cli.train", "--distributed", "--device", "cpu"))
    assert "torchrun --nproc-per-node N -m contactmimic.cli.train --distributed" in line


def test_torchrun_without_distributed_is_one_clear_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WORLD_SIZE", "2")
    line = one_error_line(run("contactmimic.cli.train", "--device", "cpu"))
    assert "without --distributed" in line and "add --distributed" in line


def test_nproc_per_node_runs_torchrun() -> None:
    cmd = torchrun_command(4, ["--task", "T", "--nproc-per-node", "4"])
    assert cmd[:5] == [sys.executable, "-m", "torch.distributed.run", "--standalone",
                       "--nproc-per-node=4"]
    assert cmd[5:] == ["-m", "contactmimic.cli.train", "--task", "T", "--nproc-per-node", "4"]


def test_distributed_device_index_is_one_clear_line() -> None:
    line = one_error_line(run("contactmimic.cli.train", "--nproc-per-node", "2", "--device",
                              "cuda:1"))
    assert "cuda:LOCAL_RANK" in line and "--device cuda" in line
