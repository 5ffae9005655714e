"""Imports point down the layers of docs/architecture.md ("Layers"), and the picture of
them (docs/images/layers.svg) is the one the tree gives.

The walk is ``tools/layer_picture.py``'s: every module of the package (``src/contactmimic``,
and ``tasks/``, ``robots/`` as ``contactmimic.tasks``, ``contactmimic.robots``) is parsed
with ``ast``; each import of another layer, at the top or inside a function, must name a
lower layer. Imports under ``if TYPE_CHECKING:`` are left out (annotations only, nothing
runs). The few imports that still point up are listed in ``KNOWN_UPWARD`` with their
reason: a new one fails here, and a listed one that is gone fails too (take it off the
list). Between modules there are no import circles (``import_cycles`` of the same walk's
``import_graph``, function-level imports included): a new one fails here.
"""

from __future__ import annotations

import ast
import importlib.util
import re
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parents[1]


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "layer_picture", REPO / "tools" / "layer_picture.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


walk = _tool()
LAYERS, KNOWN_UPWARD = walk.LAYERS, walk.KNOWN_UPWARD
imported, upward_imports = walk.imported, walk.upward_imports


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


def test_the_layer_picture_is_the_trees() -> None:
    """docs/images/layers.svg is what tools/layer_picture.py draws from the tree now."""
    committed = walk.PICTURE.read_text()
    assert committed == walk.picture(), (
        f"{walk.PICTURE.relative_to(REPO)} is stale: run python tools/layer_picture.py")


def test_the_picture_counts_a_new_import(monkeypatch: pytest.MonkeyPatch) -> None:
    """A planted import of a higher layer is counted, in red: the staleness check sees it."""
    before = walk.picture()
    assert ("errors", "cli") not in walk.layer_imports().values()
    original = walk.imported

    def planted(node: ast.AST, module: str, names: bool = False) -> Iterator[str]:
        yield from original(node, module, names)
        if module == "contactmimic.errors":
            yield "contactmimic.cli.train"

    monkeypatch.setattr(walk, "imported", planted)
    assert walk.layer_imports()[("src/contactmimic/errors.py", "contactmimic.cli.train")] \
        == ("errors", "cli")
    after = walk.picture()
    assert after != before and 'fill="#d62728"' in after.split("1 errors (")[1]


def test_no_import_circles() -> None:
    circles = walk.import_cycles(walk.import_graph())
    assert not circles, (
        "import circles between modules (pass what a module needs instead of importing its "
        "owner, or move the shared part down): "
        + "; ".join(" -> ".join([*c, c[0]]) for c in circles))


def test_the_cycle_finder_finds_the_circles_of_a_graph() -> None:
    graph = {"a": {"b"}, "b": {"c", "x"}, "c": {"a"}, "d": {"e"}, "e": {"d", "a"},
             "f": {"f"}, "g": {"a"}, "x": set()}
    assert walk.import_cycles(graph) == [["a", "b", "c"], ["d", "e"], ["f"]]
    assert walk.import_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_has_submodules_named_in_from_imports() -> None:
    graph = walk.import_graph()
    settings = graph["contactmimic.tasks.contact.settings"]
    assert "contactmimic.tasks.contact.motion_settings" in settings
    # under TYPE_CHECKING only: not an edge
    assert "contactmimic.envs.env_cfg" not in settings
    tree = ast.parse("from contactmimic.mdp import events\nfrom . import b\n")
    assert list(imported(tree, "contactmimic.sim.a", names=True)) == [
        "contactmimic.mdp", "contactmimic.mdp.events", "contactmimic.sim", "contactmimic.sim.b"]


def test_a_planted_circle_is_found(monkeypatch: pytest.MonkeyPatch) -> None:
    """A planted import of a module that imports ``errors`` back is a circle, and the picture
    counts it: the staleness check sees it."""
    graph = walk.import_graph()
    back = min(m for m, targets in graph.items()
               if "contactmimic.errors" in targets and not m.endswith(".__init__"))
    before = walk.picture()
    original = walk.imported

    def planted(node: ast.AST, module: str, names: bool = False) -> Iterator[str]:
        yield from original(node, module, names)
        if module == "contactmimic.errors":
            yield back

    monkeypatch.setattr(walk, "imported", planted)
    (circle,) = walk.import_cycles(walk.import_graph())
    assert sorted(circle) == sorted(["contactmimic.errors", back])
    after = walk.picture()
    assert after != before and "1 import circles between modules" in after
