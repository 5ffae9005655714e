"""Imports point down the layers of docs/architecture.md ("Layers").

Every module of the package (``src/contactmimic``, and ``tasks/``, ``robots/`` as
``contactmimic.tasks``, ``contactmimic.robots``) is parsed with ``ast``; each import of
another layer, at the top or inside a function, must name a lower layer. Imports under
``if TYPE_CHECKING:`` are left out (annotations only, nothing runs). The few imports that
still point up are listed in ``KNOWN_UPWARD`` with their reason: a new one fails here, and a
listed one that is gone fails too (take it off the list).
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROOTS = {"contactmimic": REPO / "src" / "contactmimic",
         "contactmimic.tasks": REPO / "tasks", "contactmimic.robots": REPO / "robots"}

LAYERS = (
    "errors",    # the error types
    "utils",     # math, text, progress, rendering and runtime helpers
    "plugins",   # entry points of installed extensions
    "motion",    # clips, forward kinematics, reference targets
    "objects",   # object configs, their MJCF, the scene editor type
    "sim",       # the compiled scene, simulator, physics engines, entities, contacts
    "robots",    # robot configs and models (the G1)
    "retarget",  # authoring and retargeting clips
    "managers",  # the term managers and their configs
    "mdp",       # robot-generic terms and what a term tells the deploy contract
    "envs",      # the manager-based env
    "registry",  # task ids -> env and runner configs
    "eval",      # rollouts, metrics, reports
    "deploy",    # the exported policy run as a robot runs it
    "rl",        # the runner, checkpoints, export, shipping
    "tasks",     # the task families (their configs name rl's runner config)
    "bench",     # timing helpers of the benchmarks
    "viewer",    # the browser viewer
    "cli",       # the commands
)
"""The layers, lowest first: a module may import from its own layer and those before it."""

KNOWN_UPWARD = {
    ("src/contactmimic/registry.py", "contactmimic.tasks"):
        "the registry finds the task modules of contactmimic.tasks at its first lookup",
}
"""(file, imported module) -> why it still points up."""


def layer(module: str) -> str | None:
    """The layer of a module of the package; the package's own ``__init__`` (run before any
    of its modules) is of the lowest."""
    parts = module.split(".")
    if parts[0] != "contactmimic" or len(parts) < 2:
        return None
    return LAYERS[0] if parts[1] == "__init__" else parts[1]


def modules() -> Iterator[tuple[str, Path]]:
    for package, root in ROOTS.items():
        for path in sorted(root.rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            name = ".".join([package, *(parts[:-1] if is_package else parts)])
            yield (name + ".__init__" if is_package else name), path


def _type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imported(node: ast.AST, module: str) -> Iterator[str]:
    """The modules ``node``'s statements import at run time (relative ones resolved against
    ``module``; ``pkg.__init__`` for a package), skipping ``if TYPE_CHECKING:`` bodies."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _type_checking(child.test):
            for stmt in child.orelse:
                yield from imported(ast.Module(body=[stmt], type_ignores=[]), module)
        elif isinstance(child, ast.Import):
            yield from (alias.name for alias in child.names)
        elif isinstance(child, ast.ImportFrom):
            if child.level:
                base = module.split(".")[:-child.level]
                yield ".".join([*base, *([child.module] if child.module else [])])
            else:
                yield child.module or ""
        else:
            yield from imported(child, module)


def upward_imports() -> dict[tuple[str, str], str]:
    """(file, imported module) -> "from-layer -> to-layer" for every import pointing up."""
    rank = {name: i for i, name in enumerate(LAYERS)}
    found = {}
    for module, path in modules():
        here = layer(module)
        assert here in rank, f"{path}: layer {here!r} is not in LAYERS"
        for target in imported(ast.parse(path.read_text()), module):
            there = layer(target)
            if there is not None and there != here:
                assert there in rank, f"{path} imports {target}: no such layer in LAYERS"
                if rank[there] > rank[here]:
                    found[(str(path.relative_to(REPO)), target)] = f"{here} -> {there}"
    return found


def test_imports_point_down_the_layers() -> None:
    found = upward_imports()
    new = {k: v for k, v in found.items() if k not in KNOWN_UPWARD}
    assert not new, ("imports that point up the layers (move the code down, or inject it): "
                     + "; ".join(f"{f} imports {m} ({v})" for (f, m), v in sorted(new.items())))
    gone = sorted(set(KNOWN_UPWARD) - set(found))
    assert not gone, f"no longer imported, take them off KNOWN_UPWARD: {gone}"


def test_the_layers_are_those_of_the_architecture_doc() -> None:
    doc = (REPO / "docs" / "architecture.md").read_text()
    listed = doc.split("<!-- layers -->")[1].split("<!-- /layers -->")[0]
    names = re.findall(r"^\d+\. `(\w+)`", listed, flags=re.MULTILINE)
    assert tuple(names) == LAYERS


def test_the_walk_sees_function_level_imports_and_skips_type_checking() -> None:
    tree = ast.parse("from typing import TYPE_CHECKING\n"
                     "if TYPE_CHECKING:\n    from contactmimic.cli import train\n"
                     "def f():\n    from ..rl import runner\n    import contactmimic.viewer\n")
    assert list(imported(tree, "contactmimic.sim.scene")) == [
        "typing", "contactmimic.rl", "contactmimic.viewer"]
