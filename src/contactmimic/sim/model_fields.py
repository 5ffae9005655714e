"""Which model fields the running event term may take from the simulator.

Event terms declare the model fields they write (``managers/event_manager.py``); the env
keeps exactly those per world. While a term runs, ``Simulator.model_field`` asks this guard,
so a term taking a field it did not declare (one shared copy: every world would get world
0's value) raises one error naming the field instead of training on the wrong physics."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence

from contactmimic.errors import UndeclaredModelFieldError


class ModelFieldGuard:
    def __init__(self, per_world_fields: Sequence[str]) -> None:
        self.per_world_fields = tuple(per_world_fields)
        self._writer: tuple[str, tuple[str, ...]] | None = None

    def check(self, name: str) -> None:
        """Raise if a term is running and did not declare ``name``."""
        if self._writer is not None and name not in self._writer[1]:
            who, declared = self._writer
            raise UndeclaredModelFieldError(
                f"{who} writes model field '{name}' but declares only {list(declared)}, so all "
                f"worlds would share one copy of it; declare it with @model_fields('{name}') "
                f"on the event function or EventTermCfg(model_fields=(..., '{name}'))")

    @contextlib.contextmanager
    def declared(self, who: str, fields: tuple[str, ...]) -> Iterator[None]:
        """While inside, only ``fields`` (those ``who`` declared) may be taken."""
        missing = [f for f in fields if f not in self.per_world_fields]
        if missing:
            raise UndeclaredModelFieldError(
                f"{who} declares model fields {missing} that this simulator keeps once for "
                "all worlds; build the simulator with them in SimCfg.per_world_fields (the "
                "env does it for its events)")
        previous, self._writer = self._writer, (who, fields)
        try:
            yield
        finally:
            self._writer = previous
