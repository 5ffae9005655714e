"""The type check sees the env: a term that reads an attribute the env does not have fails
``tools/typecheck.py``, the same term reading a real one passes, and every function of the
package is annotated (``disallow_untyped_defs``)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

PROBE = '''"""Two observation terms: one reads a real env attribute, one a typo."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def episode_time(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.episode_length_buf.float() * env.step_dt


def episode_time_typo(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.episode_lenght_buf.float() * env.step_dt


def untyped_term(env):
    return env.episode_length_buf
'''


def _typecheck_module():
    spec = importlib.util.spec_from_file_location("typecheck", REPO / "tools/typecheck.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_untyped_defs_are_disallowed() -> None:
    mypy = (REPO / "pyproject.toml").read_text().split("[tool.mypy]", 1)[1].split("\n[", 1)[0]
    assert re.search(r"^disallow_untyped_defs = true$", mypy, re.M), mypy


def test_attribute_typo_on_the_env_fails_the_type_check() -> None:
    proc = _typecheck_module().run_mypy(["envs"], probes={"_term_probe.py": PROBE})
    errors = [line for line in proc.stdout.splitlines() if ": error:" in line]
    probe = [line for line in errors if "_term_probe.py" in line]
    lines = {int(e.split(":")[1]) for e in probe}
    source = PROBE.splitlines()
    typo_line = next(i for i, t in enumerate(source, 1) if "episode_lenght_buf" in t)
    untyped_line = next(i for i, t in enumerate(source, 1) if "def untyped_term" in t)
    assert proc.returncode != 0
    assert any("episode_lenght_buf" in e and "attr-defined" in e for e in probe), proc.stdout
    assert any("no-untyped-def" in e for e in probe), proc.stdout
    assert lines == {typo_line, untyped_line}, proc.stdout  # the real attribute passes
    assert errors == probe, proc.stdout  # and the package itself is clean
