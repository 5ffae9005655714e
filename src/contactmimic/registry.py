"""Task registry: each module in ``tasks/`` registers one or more task ids."""

from __future__ import annotations

import difflib
import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any

from contactmimic.errors import UnknownTaskError
from contactmimic.rl.runner_cfg import RunnerCfg

if TYPE_CHECKING:  # the registry itself imports no simulator: listing tasks stays fast
    from contactmimic.envs.env_cfg import EnvCfg
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


@dataclass(frozen=True)
class TaskSpec:
    name: str
    env_cfg: Callable[..., EnvCfg]
    """The env config; a task with ``options`` takes them as keywords."""
    runner_cfg: Callable[[], RunnerCfg]
    description: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    """Task facts tools need (e.g. ``key_joint`` for cm-eval)."""
    env_class: type[ManagerBasedRLEnv] | None = None
    """The env class to build (a ``ManagerBasedRLEnv`` subclass); None: the library's."""
    options: tuple[str, ...] = ()
    """The ``cm-train`` options ``env_cfg`` takes (e.g. ``clip``, ``target``, ``mode``); the
    run records them (``run.json`` ``task_options``) so play and eval rebuild the env."""

    def check_options(self, options: dict[str, Any]) -> None:
        """One error line for an option this task does not take."""
        extra = [k for k in options if k not in self.options]
        if extra:
            flags = ", ".join("--" + k.replace("_", "-") for k in extra)
            takers = [t.name for t in list_tasks() if set(extra) <= set(t.options)]
            hint = f" (tasks that take it: {', '.join(takers)})" if takers else ""
            raise UnknownTaskError(f"task '{self.name}' takes no {flags}{hint}")

    def make_env(
        self, cfg: EnvCfg, num_envs: int, device: str | None = None
    ) -> ManagerBasedRLEnv:
        """The task's env: ``env_class`` (or ``ManagerBasedRLEnv``) built from ``cfg``."""
        from contactmimic.envs.rl_env import ManagerBasedRLEnv

        cls = self.env_class or ManagerBasedRLEnv
        if not issubclass(cls, ManagerBasedRLEnv):
            raise TypeError(f"task '{self.name}': env_class must subclass ManagerBasedRLEnv")
        return cls(cfg, num_envs=num_envs, device=device)


_TASKS: dict[str, TaskSpec] = {}
_loaded = False


def register_task(spec: TaskSpec) -> TaskSpec:
    if spec.name in _TASKS and _TASKS[spec.name] != spec:
        raise ValueError(f"task '{spec.name}' is registered twice")
    _TASKS[spec.name] = spec
    return spec


ENTRY_POINT_GROUP = "contactmimic.tasks"
"""Packages outside the checkout register tasks through this entry-point group: each entry
names a module (or a callable) that calls ``register_task`` when loaded, e.g. in its
pyproject.toml ``[project.entry-points."contactmimic.tasks"] my_tasks = "my_pkg.tasks"``."""


def _load_task_modules() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    import contactmimic.tasks as pkg

    _import_task_modules(pkg)
    from contactmimic.plugins import load_entry_points

    load_entry_points(ENTRY_POINT_GROUP)


def _import_task_modules(pkg: ModuleType) -> None:
    """Every module of every family folder (tasks/tracking/, tasks/contact/, ...) but the
    helpers a package names in its HELPERS (env recipes, per-robot ``config`` packages:
    imported when a task is built, never walked into)."""
    helpers = getattr(pkg, "HELPERS", ())
    for info in pkgutil.iter_modules(pkg.__path__, prefix=f"{pkg.__name__}."):
        leaf = info.name.rpartition(".")[2]
        if leaf.startswith("_") or leaf in helpers:
            continue
        module = importlib.import_module(info.name)
        if info.ispkg:
            _import_task_modules(module)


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
