"""Task registry: each module in ``tasks/`` registers one or more task ids."""

from __future__ import annotations

import difflib
import importlib
import pkgutil
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from contactmimic.errors import ContactMimicError, UnknownTaskError

if TYPE_CHECKING:  # the registry itself imports no simulator: listing tasks stays fast
    from contactmimic.envs.env_cfg import EnvCfg
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.rl.runner_cfg import RunnerCfg  # the runner's layer is above this one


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
    key_joint: Callable[[Mapping[str, Any]], str] | None = None
    """The joint whose torque cm-eval reports for a clip of the task, from the clip's
    metadata (the contact family's: by the first target body); None: ``info["key_joint"]``
    alone names it."""
    motions: Callable[..., Sequence[str]] | None = None
    """A policy of several motions: their names, from the task's options (keywords, as
    ``env_cfg`` takes them) without building the env, so ``cm-play --motion`` is checked
    before the simulator loads; None: the task follows one clip."""

    def clip_key_joint(self, metadata: Mapping[str, Any], motion: str | None = None) -> str:
        """The key joint of the task's clip: ``info["key_joint"]``, else ``key_joint`` of
        the clip's ``metadata``; for ``motion`` (one motion of a set) ``key_joint`` of that
        motion's clip."""
        fixed = None if motion else self.info.get("key_joint")
        if fixed:
            return str(fixed)
        if self.key_joint is None:
            raise ContactMimicError(
                f"task '{self.name}' names no key joint for cm-eval; give its TaskSpec "
                "info={'key_joint': JOINT} or key_joint=a function of the clip's metadata")
        return self.key_joint(metadata)

    def check_options(self, options: dict[str, Any]) -> None:
        """One error line for an option this task does not take."""
        extra = [k for k in options if k not in self.options]
        if extra:
            flags = ", ".join("--" + k.replace("_", "-") for k in extra)
            takers = [t.name for t in list_tasks() if set(extra) <= set(t.options)]
            hint = f" (tasks that take it: {', '.join(takers)})" if takers else ""
            raise UnknownTaskError(f"task '{self.name}' takes no {flags}{hint}")

    def make_env(
        self, cfg: EnvCfg, num_envs: int | None = None, device: str | None = None
    ) -> ManagerBasedRLEnv:
        """The task's env: ``env_class`` (or ``ManagerBasedRLEnv``) built from ``cfg``, with
        ``num_envs`` worlds (None: ``cfg.num_envs``)."""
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


def task_modules(path: Iterable[str], package: str) -> Iterator[str]:
    """The task modules of the family folders in ``path`` (``tasks/tracking/``,
    ``tasks/contact/``, ...): the modules directly in each folder, but the helpers a family
    names in its ``HELPERS``. A family's subpackages (``mdp/``, ``config/``) hold the
    commands, terms and recipes its tasks are built with: they are imported when a task is
    built, never to list the tasks (which needs no simulator)."""
    for family in pkgutil.iter_modules(path, prefix=f"{package}."):
        if not family.ispkg or family.name.rpartition(".")[2].startswith("_"):
            continue
        folder = importlib.import_module(family.name)
        helpers = getattr(folder, "HELPERS", ())
        for info in pkgutil.iter_modules(folder.__path__, prefix=f"{family.name}."):
            leaf = info.name.rpartition(".")[2]
            if not info.ispkg and not leaf.startswith("_") and leaf not in helpers:
                yield info.name


def _load_task_modules() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    import contactmimic.tasks as pkg

    for name in task_modules(pkg.__path__, pkg.__name__):
        importlib.import_module(name)
    from contactmimic.plugins import load_entry_points

    load_entry_points(ENTRY_POINT_GROUP)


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
