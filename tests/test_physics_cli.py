"""``--physics`` on the command-line tools: a bad choice is one error line naming the
choices, before anything starts (subprocesses; no env is built)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from test_cli import REPO, one_error_line, run

MODULES = ("contactmimic.cli.train", "contactmimic.cli.play", "contactmimic.cli.eval")


@pytest.mark.parametrize("module", MODULES)
def test_an_unknown_engine_is_one_line_naming_the_choices(module: str, tmp_path: Path) -> None:
    line = one_error_line(run(module, "--physics", "bullet", cwd=tmp_path, timeout=120))
    assert "--physics" in line and "'bullet'" in line
    assert "mujoco" in line.replace("mujoco-warp", "") and "mujoco-warp" in line


@pytest.mark.parametrize("module", MODULES)
def test_mujoco_on_cuda_is_one_line_naming_the_choices(module: str, tmp_path: Path) -> None:
    line = one_error_line(run(module, "--physics", "mujoco", "--device", "cuda", cwd=tmp_path,
                              timeout=120))
    assert "runs on the CPU, not on cuda" in line
    assert "mujoco (with --device cpu) or mujoco-warp" in line
    assert not (tmp_path / "logs").exists()


def test_the_bench_tool_checks_it_too() -> None:
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "bench_env.py"), "--physics",
                           "bullet"], capture_output=True, text=True, timeout=120, cwd=REPO)
    line = one_error_line(proc)
    assert "--physics" in line and "mujoco-warp" in line
