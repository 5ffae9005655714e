"""Type-check the package with mypy as it is installed: ``src/contactmimic`` with
``robots/`` as ``contactmimic.robots`` and ``tasks/`` as ``contactmimic.tasks`` (the
package-dir mapping of pyproject.toml, which mypy cannot read). The three folders are
linked into one temporary package tree and mypy runs on it with the settings of
``[tool.mypy]``; errors are reported with the checkout's own paths.

    python tools/typecheck.py            # the whole package
    python tools/typecheck.py deploy rl  # only these subpackages (faster)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAPPED = {"robots": REPO / "robots", "tasks": REPO / "tasks"}


def link_tree(root: Path) -> Path:
    """``root/contactmimic``: links to every entry of src/contactmimic plus the mapped
    packages."""
    pkg = root / "contactmimic"
    pkg.mkdir()
    for entry in (REPO / "src" / "contactmimic").iterdir():
        if entry.name != "__pycache__":
            os.symlink(entry, pkg / entry.name)
    for name, folder in MAPPED.items():
        os.symlink(folder, pkg / name)
    return pkg


def to_checkout_paths(text: str, pkg: Path) -> str:
    """Error lines name src/, robots/ and tasks/ files, not the temporary tree."""
    lines = []
    for line in text.splitlines(keepends=True):
        line = line.replace(f"{pkg}/", "contactmimic/")
        for name, folder in MAPPED.items():
            if line.startswith(f"contactmimic/{name}/"):
                line = f"{folder.relative_to(REPO)}/" + line[len(f"contactmimic/{name}/"):]
        if line.startswith("contactmimic/"):
            line = "src/" + line
        lines.append(line)
    return "".join(lines)


def run_mypy(subpackages: list[str], probes: dict[str, str] | None = None,
             ) -> subprocess.CompletedProcess[str]:
    """mypy over the linked package (or only ``subpackages``), with ``probes`` (module file
    name -> source) added to the package first and checked too; the output names the
    checkout's paths (a probe's as ``src/contactmimic/<name>``)."""
    with tempfile.TemporaryDirectory() as tmp:
        pkg = link_tree(Path(tmp))
        targets = [str(pkg / s) for s in subpackages] or [str(pkg)]
        for name, source in (probes or {}).items():
            (pkg / name).write_text(source)
            if subpackages:
                targets.append(str(pkg / name))
        proc = subprocess.run(
            [sys.executable, "-m", "mypy", "--config-file", str(REPO / "pyproject.toml"),
             *targets], capture_output=True, text=True, cwd=tmp)
        proc.stdout = to_checkout_paths(proc.stdout, pkg)
        proc.stderr = to_checkout_paths(proc.stderr, pkg)
        return proc


def main() -> int:
    parser = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    parser.add_argument("subpackages", nargs="*", help="e.g. deploy rl (default: everything)")
    args = parser.parse_args()
    proc = run_mypy(args.subpackages)
    sys.stdout.write(proc.stdout)
    sys.stderr.write(proc.stderr)
    return proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())
