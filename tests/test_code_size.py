"""Size and typing limits of the code (src/, tasks/, robots/, tools/).

- No file over ``MAX_FILE_LINES`` lines.
- No function over ``MAX_FUNCTION_LINES`` lines unless a ``# long: <reason>`` comment sits
  at its top (between the ``def`` and the end of its first statement, the docstring).
- ``Any`` annotations (parameters and variables) and ``type: ignore`` comments are counted
  against a ceiling, and each one carries its reason: for an ``Any``, a comment on its line
  or a comment line right above it; for an ignore, a second ``#`` after the ignore's code
  or a comment line right above it.

Files of ``BEING_SPLIT`` are left out of the size checks while they are split.
"""

from __future__ import annotations

import ast
import io
import tokenize
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROOTS = ("src", "tasks", "robots", "tools")
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 80
LONG_REASON = "# long:"

BEING_SPLIT: dict[str, str] = {}
"""Files left out of the size checks, with the reason."""

ANY_CEILING = 51
"""Was 115 when the count began."""
IGNORE_CEILING = 8
"""Was 16 when the count began."""


@dataclass(frozen=True)
class Source:
    path: str  # relative to the repository
    text: str

    @property
    def lines(self) -> list[str]:
        return self.text.splitlines()

    def comments(self) -> dict[int, list[str]]:
        """Line number -> the comments on that line, in order."""
        found: dict[int, list[str]] = {}
        for tok in tokenize.generate_tokens(io.StringIO(self.text).readline):
            if tok.type == tokenize.COMMENT:
                found.setdefault(tok.start[0], []).append(tok.string)
        return found


def sources(roots: tuple[str, ...] = ROOTS, repo: Path = REPO) -> Iterator[Source]:
    for root in roots:
        for path in sorted((repo / root).rglob("*.py")):
            if "__pycache__" not in path.parts:
                yield Source(str(path.relative_to(repo)), path.read_text())


def long_files(source: Source) -> list[str]:
    n = len(source.lines)
    return [f"{source.path}: {n} lines"] if n > MAX_FILE_LINES else []


def long_functions(source: Source) -> list[str]:
    """Functions over the limit without a ``# long:`` reason at their top."""
    lines = source.lines
    found = []
    for node in ast.walk(ast.parse(source.text)):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        assert node.end_lineno is not None
        length = node.end_lineno - node.lineno + 1
        if length <= MAX_FUNCTION_LINES:
            continue
        first = node.body[0]
        top = lines[node.lineno - 1:(first.end_lineno or first.lineno) + 1]
        if not any(line.strip().startswith(LONG_REASON) for line in top):
            found.append(f"{source.path}:{node.lineno} {node.name}: {length} lines")
    return found


def _is_any(annotation: ast.expr | None) -> bool:
    if isinstance(annotation, ast.Name):
        return annotation.id == "Any"
    if isinstance(annotation, ast.Attribute):
        return annotation.attr == "Any"
    return isinstance(annotation, ast.Constant) and annotation.value == "Any"


def any_annotations(source: Source) -> list[int]:
    """Line of each parameter or variable annotated ``Any``."""
    found = []
    for node in ast.walk(ast.parse(source.text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            params = [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg]
            found += [p.lineno for p in params if p is not None and _is_any(p.annotation)]
        elif isinstance(node, ast.AnnAssign) and _is_any(node.annotation):
            found.append(node.lineno)
    return found


def type_ignores(source: Source) -> list[int]:
    return [n for n, comments in source.comments().items()
            for c in comments if c.lstrip("# ").startswith("type: ignore")]


def unexplained_any(source: Source) -> list[str]:
    comments = source.comments()
    return [f"{source.path}:{n}" for n in sorted(set(any_annotations(source)))
            if not comments.get(n) and not _comment_above(source, n)]


def _comment_above(source: Source, n: int) -> bool:
    """Line ``n`` (1-based) follows a comment line."""
    return n >= 2 and source.lines[n - 2].strip().startswith("#")


def unexplained_ignores(source: Source) -> list[str]:
    """An ignore's reason is the text after its code (``# type: ignore[code]  # why``) or a
    comment line right above it."""
    found = []
    for n, comments in source.comments().items():
        for c in comments:
            body = c.lstrip("# ")
            if (body.startswith("type: ignore") and "#" not in body and len(comments) < 2
                    and not _comment_above(source, n)):
                found.append(f"{source.path}:{n}")
    return found


def _checked() -> list[Source]:
    return [s for s in sources() if s.path not in BEING_SPLIT]


def test_no_file_over_the_line_limit() -> None:
    found = [f for s in _checked() for f in long_files(s)]
    assert not found, found


def test_no_long_function_without_a_reason() -> None:
    found = [f for s in _checked() for f in long_functions(s)]
    assert not found, found


def test_any_annotations_under_the_ceiling_each_with_its_reason() -> None:
    every = list(sources())
    count = sum(len(any_annotations(s)) for s in every)
    assert count <= ANY_CEILING, count
    unexplained = [u for s in every if s.path not in BEING_SPLIT for u in unexplained_any(s)]
    assert not unexplained, unexplained


def test_type_ignores_under_the_ceiling_each_with_its_reason() -> None:
    every = list(sources())
    count = sum(len(type_ignores(s)) for s in every)
    assert count <= IGNORE_CEILING, count
    unexplained = [u for s in every for u in unexplained_ignores(s)]
    assert not unexplained, unexplained


def test_being_split_files_exist() -> None:
    missing = [p for p in BEING_SPLIT if not (REPO / p).is_file()]
    assert not missing, f"take these off BEING_SPLIT: {missing}"


def test_the_checks_catch_a_planted_file(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    long_def = f"def planted() -> None:\n{body}\n"
    padding = "\n" * (MAX_FILE_LINES + 1 - len(long_def.splitlines()))
    tail = "from typing import Any\n\n\ndef f(x: Any) -> None:  # type: ignore\n    pass\n"
    text = long_def + padding + tail
    source = Source("planted.py", text)
    assert long_files(source) == [f"planted.py: {len(text.splitlines())} lines"]
    assert long_functions(source) == [f"planted.py:1 planted: {MAX_FUNCTION_LINES + 1} lines"]
    explained = Source("planted.py", f"def planted() -> None:\n    {LONG_REASON} why\n{body}\n")
    assert long_functions(explained) == []
    assert len(any_annotations(source)) == 1 and len(type_ignores(source)) == 1
    assert unexplained_ignores(source) == [f"planted.py:{len(text.splitlines()) - 1}"]
    assert unexplained_any(Source("a.py", "def f(x: Any) -> None:\n    pass\n")) == ["a.py:1"]
    assert unexplained_any(Source("a.py", "def f(x: Any) -> None:  # why\n    pass\n")) == []
    assert unexplained_any(Source("a.py", "# why\ndef f(x: Any) -> None:\n    pass\n")) == []
