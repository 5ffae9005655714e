"""rsl-rl's OnPolicyRunner with the training state a run needs to continue elsewhere.

Every checkpoint (``model_N.pt``, rsl-rl's format) also records what rsl-rl does not keep:
the adaptive learning rate and the command terms' sampling state
(``CommandTerm.sampling_state``: e.g. failure counts per clip bin, a motion set's failure
rate per motion). Beside it the runner keeps one compact ``resume.pt`` (replaced at every save):
actor and critic with their observation normalisers, the iteration and that extra state,
without the optimizer's moments (Adam's first and second moments triple the size; a resumed
run starts them at zero, which costs a few iterations of slightly noisier steps). It is what
travels between machines when a policy is trained in pieces (``cm-train --resume``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from contactmimic.errors import CheckpointError
from contactmimic.rl.rsl_rl_hooks import HookedRunner

RESUME_FILE = "resume.pt"
FORMAT = "contactmimic-resume-1"
SAMPLING_KEY = "sampling_state"
"""The ``infos`` key of the command terms' sampling state: term name -> state name ->
tensor (``CommandManager.sampling_state``)."""
BIN_COUNTS_KEY = "adaptive_sampling"
"""The ``infos`` key of checkpoints that keep only the bin failure counts: term name ->
its ``bin_failed_count`` tensor."""


def atomic_save(obj: object, path: str | Path) -> None:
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


class ContactMimicRunner(HookedRunner):
    """rsl-rl's runner (with ``rl/rsl_rl_hooks.py``: one progress line per iteration,
    ``request_stop``, ``iteration_end``, a process group taken as started) whose
    checkpoints carry the learning rate and the command terms' sampling state, written
    atomically, plus the compact resume state."""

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
            state[SAMPLING_KEY] = {
                name: {k: v.detach().cpu().clone() for k, v in term_state.items()}
                for name, term_state in env.command_manager.sampling_state().items()}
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
        if hasattr(self.env, "command_manager"):
            self.env.command_manager.load_sampling_state(sampling_state(infos))
        return infos


def sampling_state(infos: dict[str, Any]) -> dict[str, dict[str, torch.Tensor]]:
    """The command terms' sampling state a checkpoint's ``infos`` holds, in either of its
    two layouts (``SAMPLING_KEY``, or ``BIN_COUNTS_KEY``: the counts alone)."""
    if SAMPLING_KEY in infos:
        return dict(infos[SAMPLING_KEY] or {})
    return {name: {"bin_failed_count": counts}
            for name, counts in (infos.get(BIN_COUNTS_KEY) or {}).items()}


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
    (a checkpoint that carries no layout is checked by the networks' shapes)."""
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
