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
from pathlib import Path
from typing import Any

import torch
from rsl_rl.runners import OnPolicyRunner

from contactmimic.errors import CheckpointError

RESUME_FILE = "resume.pt"
POLICY_FILE = "policy.pt"
"""A shipped policy (``policies/<Task>/policy.pt``): the actor and its normaliser only."""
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


class ContactMimicRunner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints carry the learning rate and the sampling state,
    written atomically, plus the compact resume state; in a distributed run it joins the
    process group that ``rl/distributed.py`` started (NCCL or gloo)."""

    def __init__(self, env: Any, train_cfg: dict, log_dir: str | None = None,
                 device: str = "cpu") -> None:
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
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

    def _extra_state(self) -> dict[str, Any]:
        state: dict[str, Any] = {"learning_rate": float(self.alg.learning_rate)}
        env = self.env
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
        try:
            loaded = torch.load(path, weights_only=False, map_location=map_location)
        except Exception as exc:  # truncated or not a torch file
            raise CheckpointError(
                f"{path} is not a readable checkpoint ({type(exc).__name__}); pass a "
                "model_N.pt or resume.pt written by cm-train") from exc
        if not isinstance(loaded, dict) or "actor_state_dict" not in loaded:
            raise CheckpointError(f"{path} holds no policy; pass a model_N.pt or resume.pt")
        if "iter" not in loaded:
            raise CheckpointError(f"{path} has no iteration count; it is not a cm-train file")
        cfg = load_cfg or {"actor": True, "critic": "critic_state_dict" in loaded,
                           "optimizer": "optimizer_state_dict" in loaded, "iteration": True}
        try:
            self.alg.load(loaded, cfg, strict)
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(
                f"{path} does not fit this task's networks ({str(exc).splitlines()[0]}); "
                "its observation or action layout differs") from exc
        infos = loaded.get("infos") or {}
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


def checkpoint_path(checkpoint: str | None, policy: str | None) -> Path:
    """The file ``cm-play``/``cm-eval`` load: ``--checkpoint`` as given, or ``policy.pt`` in
    the ``--policy`` folder (a shipped policy, with its ``run.json``)."""
    if policy:
        folder = Path(policy)
        path = folder / POLICY_FILE if folder.is_dir() else folder
        if not path.is_file():
            raise CheckpointError(
                f"--policy {policy}: no {POLICY_FILE} there; pass a policies/<Task> folder")
        return path
    if not checkpoint:
        raise CheckpointError("pass --checkpoint RUN/model_N.pt or --policy policies/<Task>")
    return Path(checkpoint)
