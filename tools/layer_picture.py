"""The package's layers and the imports between them, drawn from the modules' source.

    python tools/layer_picture.py            # writes docs/images/layers.svg
    python tools/layer_picture.py --check    # exit 1 when the committed picture is stale

Every module of the package (``src/contactmimic``, and ``tasks/``, ``robots/`` as
``contactmimic.tasks``, ``contactmimic.robots``) is parsed with ``ast``; each import of
another layer, at the top or inside a function, is counted once per (module, imported
module). Imports under ``if TYPE_CHECKING:`` are left out (annotations only, nothing runs).
The same walk is the gate of ``tests/test_layers.py`` (imports point down ``LAYERS``, the
list of docs/architecture.md's "Layers"; no import circles between modules,
``import_cycles`` of ``import_graph``), so the picture shows what the gate checks. It is
SVG written as text: the same tree gives the same bytes.
"""

from __future__ import annotations

import argparse
import ast
import math
from collections import Counter
from collections.abc import Collection, Iterator, Mapping
from pathlib import Path
from xml.sax.saxutils import escape

REPO = Path(__file__).resolve().parents[1]
ROOTS = {"contactmimic": REPO / "src" / "contactmimic",
         "contactmimic.tasks": REPO / "tasks", "contactmimic.robots": REPO / "robots"}
PICTURE = REPO / "docs" / "images" / "layers.svg"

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


def imported(node: ast.AST, module: str, names: bool = False) -> Iterator[str]:
    """The modules ``node``'s statements import at run time (relative ones resolved against
    ``module``; ``pkg.__init__`` for a package), skipping ``if TYPE_CHECKING:`` bodies. With
    ``names``, ``from pkg import x`` also gives ``pkg.x`` (a submodule, if there is one)."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _type_checking(child.test):
            for stmt in child.orelse:
                yield from imported(ast.Module(body=[stmt], type_ignores=[]), module, names)
        elif isinstance(child, ast.Import):
            yield from (alias.name for alias in child.names)
        elif isinstance(child, ast.ImportFrom):
            if child.level:
                base = module.split(".")[:-child.level]
                source = ".".join([*base, *([child.module] if child.module else [])])
            else:
                source = child.module or ""
            yield source
            if names:
                yield from (f"{source}.{alias.name}" for alias in child.names)
        else:
            yield from imported(child, module, names)


def layer_imports() -> dict[tuple[str, str], tuple[str, str]]:
    """(file, imported module) -> (from-layer, to-layer) for every import of another layer."""
    rank = {name: i for i, name in enumerate(LAYERS)}
    found = {}
    for module, path in modules():
        here = layer(module)
        assert here in rank, f"{path}: layer {here!r} is not in LAYERS"
        for target in imported(ast.parse(path.read_text()), module):
            there = layer(target)
            if there is not None and there != here:
                assert there in rank, f"{path} imports {target}: no such layer in LAYERS"
                found[(str(path.relative_to(REPO)), target)] = (here, there)
    return found


def upward_imports() -> dict[tuple[str, str], str]:
    """(file, imported module) -> "from-layer -> to-layer" for every import pointing up."""
    rank = {name: i for i, name in enumerate(LAYERS)}
    return {k: f"{a} -> {b}" for k, (a, b) in layer_imports().items() if rank[b] > rank[a]}


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports at run time (as ``imported`` walks them: at
    the top or in a function, not under ``if TYPE_CHECKING:``). ``pkg`` is ``pkg.__init__``;
    ``from pkg import x`` imports ``pkg.__init__`` and, where ``x`` is a module, ``pkg.x``.
    The packages Python runs on the way to a module (``a.__init__`` before ``a.b``) are not
    edges: a package running its own modules from its ``__init__`` is no circle."""
    paths = dict(modules())
    graph: dict[str, set[str]] = {}
    for module, path in paths.items():
        targets = set()
        for target in imported(ast.parse(path.read_text()), module, names=True):
            found = next((t for t in (target, f"{target}.__init__") if t in paths), None)
            if found is not None and found != module:
                targets.add(found)
        graph[module] = targets
    return graph


def import_cycles(graph: Mapping[str, Collection[str]]) -> list[list[str]]:
    """The import circles of ``graph``: each group of modules that reach one another through
    their imports (a strongly connected component of two modules or more, or of one that
    imports itself), as one circle through the group's first module, sorted.
    ``[a, b, c]`` reads a imports b, b imports c, c imports a."""
    order: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[set[str]] = []
    for root in sorted(graph):  # Tarjan's, with an explicit stack
        if root in order:
            continue
        work = [(root, iter(sorted(graph[root])))]
        order[root] = low[root] = len(order)
        stack.append(root)
        while work:
            here, targets = work[-1]
            there = next((t for t in targets if t in graph), None)
            if there is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[here])
                if low[here] == order[here]:
                    group = {here}
                    while (member := stack.pop()) != here:
                        group.add(member)
                    if len(group) > 1 or here in graph[here]:
                        groups.append(group)
            elif there not in order:
                order[there] = low[there] = len(order)
                stack.append(there)
                work.append((there, iter(sorted(graph[there]))))
            elif there in stack:
                low[here] = min(low[here], order[there])
    return sorted(_circle(graph, group) for group in groups)


def _circle(graph: Mapping[str, Collection[str]], group: set[str]) -> list[str]:
    """A shortest circle through the first module of ``group`` within it (breadth first)."""
    start = min(group)
    came: dict[str, str] = {}
    frontier = [start]
    while frontier:
        step = []
        for here in frontier:
            for there in sorted(graph[here]):
                if there == start:
                    path = [here]
                    while path[-1] != start:
                        path.append(came[path[-1]])
                    return path[::-1]
                if there in group and there not in came:
                    came[there] = here
                    step.append(there)
        frontier = step
    raise AssertionError(f"{sorted(group)} is not a circle")


def module_counts() -> Counter[str]:
    return Counter(layer(module) or "" for module, _ in modules())


_CELL, _ROW, _LABEL, _TOP, _PAD = 26, 22, 150, 124, 10


def picture() -> str:
    """The SVG: one row per layer, highest on top, and one column per layer, lowest on the
    left; a cell holds how many (module, imported module) pairs of the row's layer import
    the column's. Downward imports are blue, darker with the count; an upward one is red."""
    pairs = Counter(layer_imports().values())
    sizes = module_counts()
    rank = {name: i for i, name in enumerate(LAYERS)}
    n = len(LAYERS)
    width = _PAD + _LABEL + n * _CELL + _PAD
    height = _TOP + n * _ROW + 64
    most = max(pairs.values(), default=1)
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="11">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
        f'<text x="{_PAD}" y="16" font-size="13" font-weight="bold">Layers of contactmimic '
        "and the imports between them</text>",
        f'<text x="{_PAD}" y="32">Row imports column (module pairs); lowest layer left and '
        "at the bottom.</text>",
        f'<text x="{_PAD}" y="46">Generated by tools/layer_picture.py from the modules\' '
        "imports; tests/test_layers.py checks it.</text>",
    ]
    for j, name in enumerate(LAYERS):
        x = _PAD + _LABEL + j * _CELL + _CELL // 2
        out.append(f'<text x="{x}" y="{_TOP - 6}" transform="rotate(-60 {x} {_TOP - 6})">'
                   f"{j + 1} {escape(name)}</text>")
    for i, name in enumerate(reversed(LAYERS)):
        y = _TOP + i * _ROW
        r = rank[name]
        out.append(f'<text x="{_PAD + _LABEL - 6}" y="{y + _ROW - 7}" text-anchor="end">'
                   f"{r + 1} {escape(name)} ({sizes[name]})</text>")
        for j, target in enumerate(LAYERS):
            x = _PAD + _LABEL + j * _CELL
            count = pairs.get((name, target), 0)
            if j == r:
                fill = "#cccccc"
            elif count == 0:
                fill = "#f4f4f4" if j < r else "white"
            elif j > r:
                fill = "#d62728"
            else:
                shade = 0.25 + 0.75 * math.log1p(count) / math.log1p(most)
                fill = _blue(shade)
            out.append(f'<rect x="{x}" y="{y}" width="{_CELL - 1}" height="{_ROW - 1}" '
                       f'fill="{fill}"/>')
            if count:
                ink = "white" if j > r or math.log1p(count) / math.log1p(most) > 0.5 \
                    else "black"
                out.append(f'<text x="{x + _CELL // 2}" y="{y + _ROW - 7}" '
                           f'text-anchor="middle" fill="{ink}">{count}</text>')
    y = _TOP + n * _ROW + 20
    up = sum(c for (a, b), c in pairs.items() if rank[b] > rank[a])
    total = sum(pairs.values())
    out.append(f'<text x="{_PAD}" y="{y}">{sum(sizes.values())} modules, {total} imports '
               f"of another layer, {up} of them up (red; each with its reason in "
               "KNOWN_UPWARD).</text>")
    circles = import_cycles(import_graph())
    out.append(f'<text x="{_PAD}" y="{y + 14}">{len(circles)} import circles between '
               "modules (run-time imports; the gate allows none).</text>")
    out.append(f'<text x="{_PAD}" y="{y + 28}">Grey: the layer itself. (n): the layer\'s '
               "modules.</text>")
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _blue(shade: float) -> str:
    """From light to dark blue, ``shade`` in [0, 1]."""
    lo, hi = (222, 235, 247), (8, 69, 148)
    r, g, b = (round(a + (z - a) * shade) for a, z in zip(lo, hi, strict=True))
    return f"#{r:02x}{g:02x}{b:02x}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 when the committed picture is stale")
    p.add_argument("--out", type=Path, default=PICTURE, help=f"default {PICTURE}")
    args = p.parse_args()
    svg = picture()
    if args.check:
        if not args.out.is_file() or args.out.read_text() != svg:
            print(f"{args.out} is stale: run python tools/layer_picture.py")
            return 1
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(svg)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
