"""rsl-rl's OnPolicyRunner with the training state a run needs to continue elsewhere.

Every checkpoint (``model_N.pt``, rsl-rl's format) also records what rsl-rl does not keep:
the adaptive learning rate and the env's adaptive-sampling statistics (failure counts per
clip bin). Beside it the runner keeps one compact ``resume.pt`` (replaced at every save):
actor and critic with their observation normalisers, the iteration and that extra state,
without the optimizer's moments (Adam's first and second moments triple the size; a resumed
run starts them at zero, which costs a few iterations of slightly noisier steps). It is what
travels between machines when a policy is trained in pieces (``cm-train --resume``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from rsl_rl.runners import OnPolicyRunner

from contactmimic.errors import CheckpointError
from contactmimic.rl.progress import ProgressLogger

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

RESUME_FILE = "resume.pt"
FORMAT = "contactmimic-resume-1"


def atomic_save(obj: Any, path: str | Path) -> None:
    """``torch.save`` through a temporary file in the same folder and an atomic rename, so
    a run killed mid-save leaves the previous file loadable."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        torch.save(obj, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class _StopRequested(BaseException):  # not an Exception: no `except Exception` swallows it
    """Raised inside rsl-rl's loop at the first safe point after ``request_stop``."""


class ContactMimicRunner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints carry the learning rate and the sampling state,
    written atomically, plus the compact resume state; in a distributed run it joins the
    process group that ``rl/distributed.py`` started (NCCL or gloo); ``learn`` can be stopped
    cleanly (``request_stop``, e.g. from a signal handler), saving the last finished
    iteration. It prints one progress line per iteration (``rl/progress.py``); ``verbose``
    prints rsl-rl's block instead."""

    def __init__(self, env: ManagerBasedRLEnv, train_cfg: dict, log_dir: str | None = None,
                 device: str = "cpu", *, verbose: bool = False) -> None:
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        # rsl-rl builds its Logger in __init__ and first uses it in learn(): replace it,
        # with the same arguments, before anything is logged.
        self.logger = ProgressLogger(
            log_dir=log_dir, cfg=self.cfg, env_cfg=self.env.cfg, num_envs=self.env.num_envs,
            is_distributed=self.is_distributed, gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank, device=self.device)
        self.logger.verbose = verbose
        # rsl-rl stores the git diff of the repositories it is told about (its own, which a
        # pip install does not keep in git: one "Could not find git repository" line per
        # run). Record this checkout's instead, when it is one.
        self.logger.git_status_repos = _git_checkouts()

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's multi-GPU settings for an already started process group.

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

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """rsl-rl's loop, checking for a stop request after each env step and iteration."""
        logger = self.logger
        log, process_env_step = logger.log, logger.process_env_step
        finished: list[int] = []

        def check() -> None:
            if self.stop_reason is not None:
                raise _StopRequested

        def log_and_check(*args: Any, **kwargs: Any) -> None:
            log(*args, **kwargs)
            it = int(kwargs["it"])
            finished.append(it)
            check()  # a stop saves first; its iteration_end follows the save (below)
            if self.iteration_end is not None:
                self.iteration_end(it, it + 1 == int(kwargs["total_it"]))
                check()

        def process_and_check(*args: Any, **kwargs: Any) -> None:
            process_env_step(*args, **kwargs)
            check()

        # rsl-rl's learn() has no per-step or per-iteration callback: its logger's two calls
        # are the only points inside the loop, so they are wrapped here, for this call only.
        logger.log, logger.process_env_step = (  # type: ignore[method-assign]
            log_and_check, process_and_check)
        try:
            check()
            super().learn(num_learning_iterations, init_at_random_ep_len)
        except _StopRequested:
            if finished and logger.log_dir is not None:
                path = Path(logger.log_dir) / f"model_{finished[-1]}.pt"
                self.current_learning_iteration = finished[-1]
                self.save(str(path))
                self.stopped_checkpoint = path
                if self.iteration_end is not None:
                    self.iteration_end(finished[-1], True)
        finally:
            logger.log, logger.process_env_step = (  # type: ignore[method-assign]
                log, process_env_step)

    task_name: str | None = None
    """The registered task trained (set by the CLIs): saved, and checked on load."""

    def _extra_state(self) -> dict[str, Any]:
        state: dict[str, Any] = {"learning_rate": float(self.alg.learning_rate)}
        env = self.env
        if self.task_name is not None:
            state["task"] = self.task_name
        if hasattr(env, "observation_manager"):
            layout = env.observation_manager.describe()
            state["observation_layout"] = {g: [list(t) for t in ts] for g, ts in layout.items()}
        if hasattr(env, "command_manager"):
            sampling = {}
            for name, term in env.command_manager.terms.items():
                counts = getattr(term, "bin_failed_count", None)
                if counts is not None:
                    sampling[name] = counts.detach().cpu().clone()
            state["adaptive_sampling"] = sampling
        return state

    def save(self, path: str, infos: dict | None = None) -> None:
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = {**(infos or {}), **self._extra_state()}
        atomic_save(saved, path)
        compact = {
            "format": FORMAT,
            "actor_state_dict": saved["actor_state_dict"],
            "critic_state_dict": saved["critic_state_dict"],
            "iter": saved["iter"],
            "infos": saved["infos"],
        }
        atomic_save(compact, Path(path).parent / RESUME_FILE)
        self.logger.save_model(path, self.current_learning_iteration)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict:
        """Load a checkpoint or a resume state; restore the learning rate and sampling
        state; the next iteration is the one after the saved one."""
        loaded = read_checkpoint(path, map_location)
        infos = loaded.get("infos") or {}
        _check_task(path, infos.get("task"), self.task_name)
        if hasattr(self.env, "observation_manager"):
            _check_layout(path, infos.get("observation_layout"),
                          self.env.observation_manager.describe())
        cfg = load_cfg or {"actor": True, "critic": "critic_state_dict" in loaded,
                           "optimizer": "optimizer_state_dict" in loaded, "iteration": True}
        try:
            self.alg.load(loaded, cfg, strict)
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(
                f"{path} does not fit this task's networks ({_first_mismatch(exc)}); "
                "its observation or action layout differs") from exc
        if cfg.get("iteration"):
            self.current_learning_iteration = int(loaded["iter"]) + 1
        lr = infos.get("learning_rate")
        if lr is not None:
            self.alg.learning_rate = float(lr)
            for group in self.alg.optimizer.param_groups:
                group["lr"] = float(lr)
        for name, counts in (infos.get("adaptive_sampling") or {}).items():
            term = self.env.command_manager.terms.get(name)
            current = getattr(term, "bin_failed_count", None)
            if current is not None and current.shape == counts.shape:
                current.copy_(counts.to(current.device))
        return infos


def _git_checkouts() -> list[str]:
    """This package's file, if it lives in a git checkout (nothing otherwise)."""
    import contactmimic

    here = Path(contactmimic.__file__).resolve()
    return [str(here)] if any((p / ".git").exists() for p in here.parents) else []


def read_checkpoint(path: str | Path, map_location: str | None = "cpu") -> dict[str, Any]:
    """A cm-train checkpoint (``model_N.pt``, ``resume.pt`` or a shipped ``policy.pt``),
    checked for being one; the CLIs call it before building anything."""
    if not Path(path).is_file():
        raise CheckpointError(f"checkpoint {path} not found; pass a model_N.pt or resume.pt "
                              "written by cm-train")
    try:
        loaded = torch.load(path, weights_only=False, map_location=map_location)
    except Exception as exc:  # truncated or not a torch file
        raise CheckpointError(
            f"{path} is not a readable checkpoint: it is truncated (a copy or save that did "
            "not finish) or not a torch file; pass a model_N.pt or resume.pt written by "
            f"cm-train (torch said: {type(exc).__name__}: {_one_line(exc)})") from exc
    if not isinstance(loaded, dict) or "actor_state_dict" not in loaded:
        raise CheckpointError(f"{path} holds no policy; pass a model_N.pt or resume.pt")
    if "iter" not in loaded:
        raise CheckpointError(f"{path} has no iteration count; it is not a cm-train file")
    return loaded


def check_checkpoint_task(path: str | Path, task: str) -> dict[str, Any]:
    """``read_checkpoint``, refusing a checkpoint saved by another task than ``task``."""
    loaded = read_checkpoint(path)
    _check_task(path, (loaded.get("infos") or {}).get("task"), task)
    return loaded


def _check_task(path: str | Path, saved: str | None, task: str | None) -> None:
    if saved is not None and task is not None and saved != task:
        raise CheckpointError(f"{path} was trained on task {saved}, not {task}; pass a "
                              f"checkpoint of a {task} run (or run {saved})")


def _check_layout(path: str | Path, saved: dict[str, list] | None,
                  current: dict[str, list[tuple[str, int]]]) -> None:
    """Name the first observation term that differs between the checkpoint and the env
    (checkpoints from before the layout was saved are checked by the networks' shapes)."""
    if saved is None:
        return
    for group, terms in current.items():
        have = [tuple(t) for t in saved.get(group, [])]
        want = [tuple(t) for t in terms]
        if have == want:
            continue
        for i in range(max(len(have), len(want))):
            a = have[i] if i < len(have) else ("nothing", 0)
            b = want[i] if i < len(want) else ("nothing", 0)
            if a != b:
                raise CheckpointError(
                    f"{path} has another observation layout: {group} term {i} is "
                    f"{a[0]} ({a[1]}) in the checkpoint but {b[0]} ({b[1]}) in this task")


def _first_mismatch(exc: BaseException) -> str:
    """The line of a state-dict error that names the mismatching tensor, else its first."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    for ln in lines:
        if ln.startswith(("size mismatch", "Missing key", "Unexpected key")):
            return ln.rstrip(".")
    return lines[0] if lines else type(exc).__name__


def _one_line(exc: BaseException) -> str:
    """The library's message whole, its lines joined (nothing cut mid-word)."""
    return " ".join(ln.strip() for ln in str(exc).strip().splitlines() if ln.strip())
