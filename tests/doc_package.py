"""docs/extending.md's package, ``my_package``, made from the page and installed as a user
installs theirs: each block whose first line names a file (``# my_package/terms.py``,
``# pyproject.toml``) written to that file of a package folder, with the empty
``my_package/__init__.py`` the page names, then ``pip install --no-deps
--no-build-isolation --target SITE`` of that folder, so the modules and the entry points
come from the installed distribution (``SITE/my_package-0.1.0.dist-info``), never from the
repository's import path. ``--no-build-isolation`` builds with the setuptools installed
beside contactmimic (torch and tensorboard require it), so nothing is downloaded."""

from __future__ import annotations

import atexit
import functools
import importlib
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "extending.md"
PACKAGE = "my_package"
CHECKOUT_FILES = ("tasks/contact/my_motion.py",)
"""The page's blocks that are files of the checkout, not of the package."""
_BLOCK = re.compile(r"```(python|toml)\n(.*?)```", flags=re.S)


def page_files() -> dict[str, str]:
    """Every block of the page by the file its first line names (``# <path>``)."""
    files: dict[str, str] = {}
    for _, block in _BLOCK.findall(PAGE.read_text()):
        first = block.splitlines()[0]
        assert first.startswith("# "), f"a block of {PAGE.name} names no file: {first!r}"
        name = first.removeprefix("# ").strip()
        assert name not in files, f"{name} is two blocks of {PAGE.name}"
        files[name] = block
    return files


def write_package(root: Path) -> Path:
    """The package folder of the page under ``root``."""
    src = root / "my-package"
    for name, text in page_files().items():
        if name in CHECKOUT_FILES:
            continue
        path = src / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    (src / PACKAGE / "__init__.py").write_text("")
    return src


def install(src: Path, site: Path) -> None:
    """``pip install`` of the package folder ``src`` into ``site`` (no index, no deps)."""
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
         "--no-build-isolation", "--target", str(site), str(src)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


@functools.cache
def installed_site() -> Path:
    """The folder the page's package is installed in (once per session, removed at exit)."""
    root = Path(tempfile.mkdtemp(prefix="cm_doc_package_"))
    atexit.register(shutil.rmtree, root, True)
    site = root / "site"
    install(write_package(root), site)
    assert (site / PACKAGE / "terms.py").is_file()
    assert [p.name for p in site.glob("my_package-*.dist-info")] == ["my_package-0.1.0.dist-info"]
    return site


@functools.cache
def doc_package() -> dict[str, Any]:
    """The installed package on this interpreter's path, its entry points loaded as
    contactmimic loads them (the task and object groups), and the public names of its
    modules (``CountingEnv``, ``make_bench``, ...)."""
    site = installed_site()
    sys.path.insert(0, str(site))
    importlib.invalidate_caches()
    from contactmimic.plugins import load_entry_points
    from contactmimic.registry import ENTRY_POINT_GROUP, list_tasks

    list_tasks()  # the shipped tasks first, then the entry points (if not loaded before)
    from contactmimic.objects.library import OBJECT_ENTRY_POINT_GROUP

    loaded = load_entry_points(ENTRY_POINT_GROUP) + load_entry_points(OBJECT_ENTRY_POINT_GROUP)
    assert {"my_tasks", "my_objects", "my_ottoman"} <= set(loaded), loaded
    names: dict[str, Any] = {}
    for name in sorted(page_files()):
        if name.startswith(f"{PACKAGE}/"):
            module = module_of(name)
            assert Path(module.__file__ or "").is_relative_to(site), module.__file__
            names.update({k: v for k, v in vars(module).items() if not k.startswith("_")})
    return names


def module_of(file: str) -> ModuleType:
    """The installed module of the page's ``file`` (``my_package/terms.py``)."""
    return importlib.import_module(file.removesuffix(".py").replace("/", "."))
