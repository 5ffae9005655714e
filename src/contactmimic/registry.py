"""Task registry: each module in ``tasks/`` registers one or more task ids."""

from __future__ import annotations

import difflib
import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.errors import UnknownTaskError
from contactmimic.rl.runner_cfg import RunnerCfg


@dataclass(frozen=True)
class TaskSpec:
    name: str
    env_cfg: Callable[[], EnvCfg]
    runner_cfg: Callable[[], RunnerCfg]
    description: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    """Task facts tools need (e.g. ``key_joint`` for cm-eval)."""


_TASKS: dict[str, TaskSpec] = {}
_loaded = False


def register_task(spec: TaskSpec) -> TaskSpec:
    if spec.name in _TASKS and _TASKS[spec.name] != spec:
        raise ValueError(f"task '{spec.name}' is registered twice")
    _TASKS[spec.name] = spec
    return spec


def _load_task_modules() -> None:
    global _loaded
    if _loaded:
        return
    import contactmimic.tasks as pkg

    for info in pkgutil.iter_modules(pkg.__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{pkg.__name__}.{info.name}")
    _loaded = True


def list_tasks() -> list[TaskSpec]:
    _load_task_modules()
    return [_TASKS[k] for k in sorted(_TASKS)]


def get_task(name: str) -> TaskSpec:
    _load_task_modules()
    if name not in _TASKS:
        close = difflib.get_close_matches(name, list(_TASKS), n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise UnknownTaskError(
            f"unknown task '{name}'{hint}; run `cm-train --list` to see the registered tasks"
        )
    return _TASKS[name]
