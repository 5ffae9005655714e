"""Every file the docs name exists: each backticked path of docs/*.md and README.md ending
in .py, .md, .xml or .toml (``sim/robot.py``, ``tasks/contact/settings.py``,
``config/g1/env_cfg.py``), and each name after ``::`` (``sim/entities.py::Scene``) is
in that file. Text only: no simulator.

A path is looked up from the repository root, the package (``src/contactmimic/``), each
task family (``tasks/<family>/``) and each package folder (``src/contactmimic/<pkg>/``),
as the pages write paths relative to where they speak from; a bare file name is looked up
anywhere in the tree when it is a module (a bare ``scene.xml`` or ``curve.md`` is a file a
tool writes). Paths of the reader's own files (``my_*``, ``my_package/...``) and
placeholders (``<Task>``, ``DIR``) are not files of the tree."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [*sorted((REPO / "docs").glob("*.md")), REPO / "README.md"]
SKIP_DIRS = {".git", ".venv", "logs", "__pycache__", ".warp_cache", "node_modules"}

_INLINE = re.compile(r"`([^`]+)`")
"""An inline code span (it may run over a line break, as Markdown's do)."""
_PATH = re.compile(r"^(?P<path>[\w./-]+\.(?:py|md|xml|toml))(?:::(?P<name>[\w.]+)(?:\(\))?)?$")


def _prose(text: str) -> str:
    """The page without its fenced blocks (code a reader writes, not files of the tree)."""
    return re.sub(r"```.*?```", "", text, flags=re.S)


def named_paths(page: Path) -> list[tuple[str, str | None]]:
    """(path, name after ``::`` or None) of every backticked file path of ``page``."""
    out = []
    for token in _INLINE.findall(_prose(page.read_text())):
        m = _PATH.match(" ".join(token.split()))
        if m is None:
            continue
        parts = m["path"].split("/")
        if any(p.startswith("my_") or re.fullmatch(r"[A-Z][A-Z_]*", p) for p in parts):
            continue
        if len(parts) == 1 and not parts[0].endswith(".py"):
            continue
        out.append((m["path"], m["name"]))
    return out


def _roots() -> list[Path]:
    pkg = REPO / "src" / "contactmimic"
    families = sorted(p for p in (REPO / "tasks").iterdir() if p.is_dir())
    subpackages = sorted(p for p in pkg.iterdir() if p.is_dir())
    return [REPO, pkg, *families, *subpackages]


def _basenames() -> set[str]:
    names: set[str] = set()
    for _, dirs, files in os.walk(REPO):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS and not d.endswith(".egg-info")]
        names.update(files)
    return names


def resolve(path: str) -> Path | None:
    """The file ``path`` names, or None."""
    for root in _roots():
        if (root / path).is_file():
            return root / path
    return None


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_named_file_exists(page: Path) -> None:
    basenames = _basenames()
    missing = []
    for path, name in named_paths(page):
        if "/" not in path:
            if path not in basenames:
                missing.append(path)
            continue
        found = resolve(path)
        if found is None:
            missing.append(path)
        elif name and not re.search(rf"\b{re.escape(name.split('.')[0])}\b", found.read_text()):
            missing.append(f"{path}::{name}")
    assert not missing, f"{page.name} names what the tree does not have: {missing}"


def test_the_check_finds_a_missing_file(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("See `sim/robot.py::RobotView`, `sim/no_such_module.py` and\n"
                    "```python\n# `sim/in_a_block.py`\n```\n`tasks/contact/my_motion.py`,\n"
                    "`DIR/results.md`, `scene.xml`, `robot.py`.\n")
    paths = named_paths(page)
    assert paths == [("sim/robot.py", "RobotView"), ("sim/no_such_module.py", None),
                     ("robot.py", None)]
    assert resolve("sim/robot.py") is not None and resolve("sim/no_such_module.py") is None
