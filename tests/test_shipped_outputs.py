"""A shipped policy folder is never overwritten implicitly: ``cm-eval --policy`` and
``cm-deploy-check --policy`` with their default flags write into ``logs/policies/<Task>/``
of the working directory and say so, and the shipped files stay byte for byte as they
were; what they print names what they ran with (cm-eval's step cap, the physics of the
cm-eval results the deploy check compares with)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "policies" / "Sit-And-Squat"


def digest(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` by its relative path, with its SHA-256."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def command(cwd: Path, module: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    proc = subprocess.run([sys.executable, "-m", f"contactmimic.cli.{module}", *args],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return proc


@pytest.fixture
def shipped(tmp_path: Path) -> Path:
    """A copy of the shipped Sit-And-Squat folder (``policies/Sit-And-Squat`` of a checkout
    in ``tmp_path``), the working directory its parent's parent."""
    folder = tmp_path / "policies" / "Sit-And-Squat"
    shutil.copytree(SHIPPED, folder)
    return folder


def test_eval_of_a_shipped_policy_writes_beside_it_and_says_its_step_cap(shipped: Path) -> None:
    before = digest(shipped)
    cwd = shipped.parents[1]
    proc = command(cwd, "eval", "--policy", "policies/Sit-And-Squat", "--episodes", "1",
                   "--max-steps", "3", "--device", "cpu", "--quiet")
    assert digest(shipped) == before  # the shipped 64-episode results are untouched
    out = cwd / "logs" / "policies" / "Sit-And-Squat" / "eval"
    result = json.loads((out / "results.json").read_text())
    assert result["episodes"] == 1 and result["max_steps"] == 3
    assert f"wrote {Path('logs/policies/Sit-And-Squat/eval/results.json')}" in proc.stdout
    assert "the shipped policies/Sit-And-Squat/eval is left as it is" in proc.stdout
    (header,) = [ln for ln in proc.stdout.splitlines() if ln.startswith("# ")]
    assert header == ("# Sit-And-Squat (1 episode per set, each at most 3 steps, physics "
                      "mujoco, checkpoint `policies/Sit-And-Squat/policy.pt`)")
    assert (out / "results.md").read_text().startswith(header + "\n")


def test_deploy_check_of_a_shipped_policy_writes_beside_it_and_names_the_eval_physics(
    shipped: Path,
) -> None:
    before = digest(shipped)
    cwd = shipped.parents[1]
    proc = command(cwd, "deploy_check", "--policy", "policies/Sit-And-Squat", "--max-steps",
                   "2", "--quiet")
    assert digest(shipped) == before and not (shipped / "deploy").exists()
    out = cwd / "logs" / "policies" / "Sit-And-Squat" / "deploy"
    assert (out / "deploy.md").is_file() and (out / "deploy.json").is_file()
    assert "outside the shipped folder policies/Sit-And-Squat" in proc.stdout
    # the rows it compares with are the shipped ones, and the line says their physics
    recorded = json.loads((shipped / "eval" / "results.json").read_text())["physics"]
    assert recorded == "mujoco"
    (line,) = [ln for ln in proc.stdout.splitlines() if ln.startswith("cm-eval rows:")]
    assert line.endswith("64 episodes per set, the whole clip, physics mujoco.")
    assert "mujoco-warp" not in proc.stdout


def test_out_replaces_explicitly_and_a_run_folder_keeps_its_own_eval(tmp_path: Path) -> None:
    from contactmimic.rl.shipped import output_folder

    run = tmp_path / "logs" / "sit_and_squat" / "2026-12-21_run"
    run.mkdir(parents=True)
    (run / "run.json").write_text("{}")
    (run / "model_5.pt").write_bytes(b"")
    assert output_folder(run, "eval", None) == (run / "eval", "")  # the user's run folder
    assert output_folder(SHIPPED, "eval", "x/y") == (Path("x/y"), "")  # --out: as asked
    folder, note = output_folder(SHIPPED, "eval", None)
    assert folder == Path("logs/policies/Sit-And-Squat/eval") and "--out" in note
