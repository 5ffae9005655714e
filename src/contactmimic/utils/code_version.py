"""Which code is running: its git commit, and a digest of its Python sources that still
names it where the tree was copied without its history (no ``.git``).

The digest is computed the way git names file contents: over the sorted
``(path, git blob id)`` pairs of the ``.py`` files of the three package folders
(``src/contactmimic``, ``tasks``, ``robots``, as the repository lays them out). So a commit's
digest follows from ``git ls-tree`` alone, and ``commit_of_digest`` finds the commit of code
that ran somewhere without git (``tools/ship_policy.py`` and ``tools/summarize_run.py`` do,
on a checkout); code with uncommitted changes matches no commit.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from collections.abc import Iterable
from pathlib import Path

UNKNOWN = "unknown"
PACKAGE_FOLDERS = {"contactmimic": "src/contactmimic", "contactmimic.tasks": "tasks",
                   "contactmimic.robots": "robots"}
"""Each package of the distribution and its folder in the repository."""


def repo_root() -> Path:
    """The folder this package's repository layout starts at (an installed copy: the
    ``contactmimic`` folder's parent's parent, where git finds nothing)."""
    return Path(__file__).resolve().parents[3]


def git_commit(root: Path | None = None) -> str | None:
    """The short commit of the checkout at ``root`` (default: this code's), None outside a
    git checkout (or without git)."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True, cwd=root or Path(__file__).resolve().parent)
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip() or None


def _blob_id(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def _digest(entries: Iterable[tuple[str, str]]) -> str:
    h = hashlib.sha256()
    for path, blob in sorted(entries):
        h.update(f"{path} {blob}\n".encode())
    return h.hexdigest()[:16]


def _package_dirs() -> dict[str, Path]:
    """Each repository folder of ``PACKAGE_FOLDERS`` and where its package is loaded from."""
    import importlib

    out = {}
    for package, folder in PACKAGE_FOLDERS.items():
        module = importlib.import_module(package)
        out[folder] = Path(next(iter(module.__path__))).resolve()
    return out


def source_digest() -> str:
    """The digest of the Python sources this process imports its packages from."""
    dirs = _package_dirs()
    entries = []
    for folder, base in dirs.items():
        inner = [d for d in dirs.values() if base in d.parents]  # an installed copy nests
        for path in base.rglob("*.py"):                          # tasks/ in contactmimic/
            if "__pycache__" in path.parts or any(d in path.parents for d in inner):
                continue
            rel = path.relative_to(base).as_posix()
            entries.append((f"{folder}/{rel}", _blob_id(path.read_bytes())))
    return _digest(entries)


def commit_digest(commit: str, root: Path | None = None) -> str | None:
    """The source digest of ``commit`` in the checkout at ``root`` (None: no such commit)."""
    try:
        out = subprocess.run(["git", "ls-tree", "-r", commit, "--", *PACKAGE_FOLDERS.values()],
                             capture_output=True, text=True, check=True,
                             cwd=root or repo_root())
    except (OSError, subprocess.CalledProcessError):
        return None
    entries = []
    for line in out.stdout.splitlines():
        meta, path = line.split("\t", 1)
        if path.endswith(".py") and meta.split()[1] == "blob":
            entries.append((path, meta.split()[2]))
    return _digest(entries)


def commit_of_digest(digest: str, root: Path | None = None, depth: int = 400) -> str | None:
    """The newest of the last ``depth`` commits (every branch) whose sources have
    ``digest``, as a short commit; None when none has (or outside a checkout)."""
    try:
        out = subprocess.run(["git", "rev-list", f"--max-count={depth}", "--all"],
                             capture_output=True, text=True, check=True,
                             cwd=root or repo_root())
    except (OSError, subprocess.CalledProcessError):
        return None
    for sha in out.stdout.split():
        if commit_digest(sha, root) == digest:
            return sha[:7]
    return None


def code_commit(earlier: Iterable[dict] = ()) -> tuple[str, str]:
    """This code's commit and how it is known: ``git`` (a checkout), ``CONTACTMIMIC_COMMIT``
    (set where the tree was copied without its history), ``pieces`` (an ``earlier`` run
    piece that ran the very same sources, by ``source_digest``), else (``unknown``,
    ``none``): the digest recorded beside it names the code until a checkout finds its
    commit (``commit_of_digest``)."""
    commit = git_commit()
    if commit:
        return commit, "git"
    env = os.environ.get("CONTACTMIMIC_COMMIT")
    if env:
        return env, "CONTACTMIMIC_COMMIT"
    digest = source_digest()
    for piece in earlier:
        if piece.get("source_digest") == digest and piece.get("commit", UNKNOWN) != UNKNOWN:
            return str(piece["commit"]), "pieces"
    return UNKNOWN, "none"
