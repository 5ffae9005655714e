"""Quantities several terms of one env step read (the reference and robot poses, the
tracking errors, the commanded contact labels): built by the first term that asks, then
shared, so the step runs each computation once.

The cache holds values only inside a *window*, a stretch of the step in which nothing
writes the state they come from: the env opens one after the physics (refresh of the
commands, terminations, rewards, the before-reset hooks: they only read) and one around
the observations. A window starts and ends empty; outside a window every read builds its
value afresh (a tool that writes state between steps never sees an old one). The windows
open and close at the same points of every step, so a CUDA graph of the step records the
same work as the eager step.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterator
from contextlib import contextmanager
from typing import TypeVar, cast

T = TypeVar("T")


class StepCache:
    """Values by key, kept while a window is open (``window``)."""

    def __init__(self) -> None:
        self._values: dict[Hashable, object] = {}
        self._open = False

    @property
    def is_open(self) -> bool:
        return self._open

    def get(self, key: Hashable, build: Callable[[], T]) -> T:
        """The value of ``key`` built once in the open window; outside a window ``build()``
        every time."""
        if not self._open:
            return build()
        if key in self._values:
            return cast(T, self._values[key])  # built by the same key's build
        value = self._values[key] = build()
        return value

    @contextmanager
    def window(self) -> Iterator[None]:
        """A stretch of the step that only reads the state: values built in it are shared
        and dropped at its end. A window opened inside an open one is part of it."""
        if self._open:
            yield
            return
        self._values.clear()
        self._open = True
        try:
            yield
        finally:
            self._open = False
            self._values.clear()


def shared(owner: object, key: Hashable, build: Callable[[], T]) -> T:
    """``build()`` once per window of ``owner``'s env (``owner.env.step_cache``, or
    ``owner.step_cache`` for the env itself); an owner without one builds every time."""
    cache = getattr(owner, "step_cache", None)
    if cache is None:
        cache = getattr(getattr(owner, "env", None), "step_cache", None)
    if cache is None:
        return build()
    return cache.get((id(owner), key), build)
