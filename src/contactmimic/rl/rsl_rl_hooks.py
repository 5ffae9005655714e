"""Every place where contactmimic changes rsl-rl's ``OnPolicyRunner`` past its public API.

Tested with rsl-rl-lib ``TESTED_WITH`` (5.5.2). rsl-rl's ``learn`` has no callback inside
its loop, builds its own ``Logger`` and starts its own NCCL process group; training here
needs one progress line per iteration, a hook after each iteration (the on/off contact
check), a clean stop at a signal and a process group started beforehand (NCCL or gloo).
The hooks, each relying on what ``check_rsl_rl`` verifies when a runner is built (one
error line naming what the installed rsl-rl lacks):

1. ``HookedLogger`` replaces ``OnPolicyRunner.logger`` right after ``OnPolicyRunner.__init__``
   (built with the same arguments, before anything is logged). ``learn`` calls its
   ``process_env_step`` once per env step and its ``log`` once per iteration (keywords
   ``it``, ``start_it``, ``total_it``, ``collect_time``, ``learn_time``): these two calls
   are the only points inside the loop, so they carry the stop check and the iteration
   hook. ``log`` keeps rsl-rl's scalars and prints one line (``rl/progress.py``) instead of
   rsl-rl's block; the line reads the logger's ``writer``, ``tot_time``, ``rewbuffer`` and
   ``lenbuffer``. ``git_status_repos`` names this checkout (rsl-rl's own is a pip install,
   not a git checkout: one "Could not find git repository" line per run), and its
   ``_store_code_state``, which writes ``git/<checkout>.diff``, prints its "Storing git
   diff" line only with ``--verbose``.
2. ``HookedRunner._configure_multi_gpu`` overrides rsl-rl's private method of that name
   (it sets ``gpu_world_size``, ``gpu_global_rank``, ``gpu_local_rank``,
   ``is_distributed`` and ``cfg["multi_gpu"]``) to take a process group that
   ``rl/distributed.py`` started as it is.
3. The stop: ``StopRequested`` (a ``BaseException``) raised from the logger's two calls
   leaves ``learn`` through its ``except BaseException`` (which closes the log writer as
   aborted and re-raises); ``HookedRunner.learn`` catches it and saves the last finished
   iteration.

``runner.py`` overrides only the public ``save`` and ``load`` (rsl-rl's checkpoint dict:
``alg.save()`` plus ``iter`` and ``infos``).
"""

from __future__ import annotations

import contextlib
import inspect
import io
import os
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from contactmimic.errors import ContactMimicError
from contactmimic.rl.progress import IterationStats, report_iteration

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

TESTED_WITH = "5.5.2"
"""The rsl-rl-lib release these hooks are tested with."""

_METHODS: tuple[tuple[type, str, tuple[str, ...], str], ...] = (
    (OnPolicyRunner, "_configure_multi_gpu", (), "joining a process group started before it"),
    (OnPolicyRunner, "learn", ("num_learning_iterations", "init_at_random_ep_len"),
     "the stop and save at a signal"),
    (Logger, "__init__", ("log_dir", "cfg", "env_cfg", "num_envs", "is_distributed",
                          "gpu_world_size", "gpu_global_rank", "device"),
     "replacing the runner's logger"),
    (Logger, "log", ("it", "start_it", "total_it", "collect_time", "learn_time"),
     "the progress line and the hook after each iteration"),
    (Logger, "process_env_step", (), "the stop check after each env step"),
    (Logger, "_store_code_state", (), "writing git/<checkout>.diff without a line about it"),
)
"""(class, method, parameters the hooks pass or read, what relies on it)."""

_LOGGER_ATTRS = ("writer", "tot_time", "rewbuffer", "lenbuffer", "git_status_repos",
                 "log_dir", "num_envs", "gpu_world_size", "cfg")
"""Attributes of rsl-rl's ``Logger`` the progress line and the stop save read."""


class RslRlVersionError(ContactMimicError):
    """The installed rsl-rl lacks a method or attribute a hook of this module relies on."""


def installed_version() -> str:
    try:
        return version("rsl-rl-lib")
    except PackageNotFoundError:
        return "unknown"


def _missing(what: str, why: str) -> RslRlVersionError:
    return RslRlVersionError(
        f"the installed rsl-rl-lib {installed_version()} has no {what}, which {why} relies "
        f"on (tested with rsl-rl-lib {TESTED_WITH}); install it with "
        f"pip install 'rsl-rl-lib=={TESTED_WITH}'")


def check_rsl_rl() -> None:
    """One error line when rsl-rl lacks a method (or a parameter of one) a hook uses."""
    for cls, name, params, why in _METHODS:
        method = getattr(cls, name, None)
        if not callable(method):
            raise _missing(f"{cls.__name__}.{name}", why)
        have = inspect.signature(method).parameters
        for p in params:
            if p not in have:
                raise _missing(f"parameter {p!r} of {cls.__name__}.{name}", why)


def check_logger(logger: Any) -> None:  # Any: rsl-rl's logger
    """One error line when rsl-rl's logger lacks an attribute the hooks read."""
    for name in _LOGGER_ATTRS:
        if not hasattr(logger, name):
            raise _missing(f"Logger.{name}", "the progress line")


class StopRequested(BaseException):  # not an Exception: no `except Exception` swallows it
    """Raised inside rsl-rl's loop at the first safe point after a stop request."""


class HookedLogger(Logger):
    """Hook 1 (tested with rsl-rl-lib 5.5.2): rsl-rl's logger (tensorboard, checkpoints,
    git state unchanged) printing each iteration as one line (``rl/progress.py``) and
    calling ``on_env_step`` after each env step and ``on_iteration(it, total_it)`` after
    each iteration is logged, on every rank.

    Only rank 0 has a writer, so only it prints. ``verbose`` prints rsl-rl's block
    instead."""

    verbose: bool = False
    on_env_step: Callable[[], None] | None = None
    on_iteration: Callable[[int, int], None] | None = None

    def process_env_step(self, *args: Any, **kwargs: Any) -> None:  # Any: rsl-rl's
        super().process_env_step(*args, **kwargs)
        if self.on_env_step is not None:
            self.on_env_step()

    def log(self, it: int, start_it: int, total_it: int, collect_time: float,
            learn_time: float, *args: Any, **kwargs: Any) -> None:  # Any: rsl-rl's
        logged = (it, start_it, total_it, collect_time, learn_time, *args)
        if self.verbose:
            super().log(*logged, **kwargs)
        else:
            # rsl-rl writes the scalars and prints in one method: keep the first, drop the print.
            with contextlib.redirect_stdout(io.StringIO()):
                super().log(*logged, **kwargs)
            if self.writer is not None:
                report_iteration(self.stats(it, start_it, total_it, collect_time + learn_time))
        if self.on_iteration is not None:
            self.on_iteration(it, total_it)

    def _store_code_state(self) -> list[str]:
        """rsl-rl's ``git/<checkout>.diff`` (the commit, status and diff of the checkout
        the run started from), written as rsl-rl writes it; its "Storing git diff" line is
        printed only with ``verbose``."""
        if self.verbose:
            return super()._store_code_state()
        with contextlib.redirect_stdout(io.StringIO()):
            return super()._store_code_state()

    def stats(self, it: int, start_it: int, total_it: int, it_time: float) -> IterationStats:
        """Iteration ``it`` as the progress line shows it (``tot_time`` includes it)."""
        return IterationStats(
            it=it, start_it=start_it, total_it=total_it, it_time=it_time,
            steps=self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size,
            tot_time=float(self.tot_time), rewards=list(self.rewbuffer),
            lengths=list(self.lenbuffer))


class HookedRunner(OnPolicyRunner):
    """rsl-rl's runner with this module's hooks: the ``HookedLogger``, a process group
    taken as started, ``request_stop`` and ``iteration_end``."""

    logger: HookedLogger

    def __init__(self, env: ManagerBasedRLEnv, train_cfg: dict, log_dir: str | None = None,
                 device: str = "cpu", *, verbose: bool = False) -> None:
        check_rsl_rl()
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        check_logger(self.logger)
        self.logger = HookedLogger(
            log_dir=log_dir, cfg=self.cfg, env_cfg=self.env.cfg, num_envs=self.env.num_envs,
            is_distributed=self.is_distributed, gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank, device=self.device)
        self.logger.verbose = verbose
        self.logger.git_status_repos = _git_checkouts()
        self.logger.on_env_step = self._check_stop
        self.logger.on_iteration = self._iteration_logged
        self._finished: list[int] = []

    def _configure_multi_gpu(self) -> None:
        """Hook 2 (tested with rsl-rl-lib 5.5.2): rsl-rl's multi-GPU settings for an
        already started process group.

        rsl-rl's own setup starts an NCCL group and requires ``cuda:LOCAL_RANK``; a group
        started beforehand (``setup_distributed``: NCCL on the rank's card, or gloo on the
        CPU) is taken as it is, and the rest of rsl-rl's multi-GPU path (parameter
        broadcast, gradient and normaliser averaging, logging on rank 0) runs unchanged.
        """
        dist = torch.distributed
        if not (dist.is_available() and dist.is_initialized()):
            super()._configure_multi_gpu()
            return
        self.gpu_world_size = dist.get_world_size()
        self.gpu_global_rank = dist.get_rank()
        self.gpu_local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        self.is_distributed = self.gpu_world_size > 1
        self.cfg["multi_gpu"] = {
            "global_rank": self.gpu_global_rank,
            "local_rank": self.gpu_local_rank,
            "world_size": self.gpu_world_size,
        } if self.is_distributed else None

    stop_reason: str | None = None
    """Why ``learn`` was asked to stop (a signal name), else None."""
    stopped_checkpoint: Path | None = None
    """The checkpoint ``learn`` saved when it stopped early (None if none was due)."""

    iteration_end: Callable[[int, bool], None] | None = None
    """Called as ``iteration_end(it, piece_end)`` after iteration ``it`` is logged, and
    with ``piece_end`` True after the last one of this ``learn`` call (after its save when
    it stopped early; the call may come twice for that iteration). The on/off contact
    check (``rl/on_off_check.py``) is one."""

    def request_stop(self, reason: str) -> None:
        """Stop ``learn`` at the next env step or iteration end (safe to call from a signal
        handler: it only sets a flag). The networks are those of the last finished
        iteration, which is saved; a rollout under way is dropped."""
        self.stop_reason = reason

    def _check_stop(self) -> None:
        if self.stop_reason is not None:
            raise StopRequested

    def _iteration_logged(self, it: int, total_it: int) -> None:
        self._finished.append(it)
        self._check_stop()  # a stop saves first; its iteration_end follows the save
        if self.iteration_end is not None:
            self.iteration_end(it, it + 1 == total_it)
            self._check_stop()

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """Hook 3 (tested with rsl-rl-lib 5.5.2): rsl-rl's loop, stopping at the first env
        step or iteration end after ``request_stop`` and saving the last finished
        iteration."""
        self._finished = []
        try:
            self._check_stop()
            super().learn(num_learning_iterations, init_at_random_ep_len)
        except StopRequested:
            finished, log_dir = self._finished, self.logger.log_dir
            if finished and log_dir is not None:
                path = Path(log_dir) / f"model_{finished[-1]}.pt"
                self.current_learning_iteration = finished[-1]
                self.save(str(path))
                self.stopped_checkpoint = path
                if self.iteration_end is not None:
                    self.iteration_end(finished[-1], True)


def _git_checkouts() -> list[str]:
    """This package's file, if it lives in a git checkout (nothing otherwise)."""
    import contactmimic

    here = Path(contactmimic.__file__).resolve()
    return [str(here)] if any((p / ".git").exists() for p in here.parents) else []
