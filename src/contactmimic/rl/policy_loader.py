"""One way from a trained policy on disk to an env and the policy acting in it.

A policy on disk is a checkpoint of a ``cm-train`` run folder (``model_N.pt`` or
``resume.pt``, with the run's ``run.json`` beside it) or a shipped policy
(``policies/<Task>/policy.pt`` + ``run.json``, ``rl/ship.py``). ``read_run`` is the one
reader of ``run.json`` (``cm-train --resume``, ``cm-play``, ``cm-eval``, the viewer and the
tools); ``load_policy`` rebuilds the env the policy was trained in (the task plus the
overrides ``cm-train`` recorded) and loads the policy into it. Every problem a user can
cause (a missing file, a checkpoint of another task, another observation layout) is one
``CheckpointError`` line, raised before minutes are spent building an env where possible.
"""

from __future__ import annotations

import contextlib
import io
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from contactmimic.errors import CheckpointError

if TYPE_CHECKING:
    from tensordict import TensorDict
    from torch import Tensor

    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.registry import TaskSpec
    from contactmimic.rl.runner import ContactMimicRunner

RUN_FILE = "run.json"
POLICY_FILE = "policy.pt"
"""A shipped policy (``policies/<Task>/policy.pt``): the actor and its normaliser only."""


def policy_file(checkpoint: str | None, policy: str | None) -> Path:
    """The file to load: ``--checkpoint`` as given, or ``policy.pt`` in the ``--policy``
    folder (a shipped policy, with its ``run.json``)."""
    if policy:
        folder = Path(policy)
        if not folder.exists():
            raise CheckpointError(
                f"--policy {policy}: no such folder; a policy folder is made from a cm-train "
                f"run folder with `python tools/ship_policy.py RUN_DIR` (it writes "
                f"policies/<Task>), or pass --checkpoint RUN_DIR/model_N.pt")
        path = folder / POLICY_FILE if folder.is_dir() else folder
        if not path.is_file():
            raise CheckpointError(
                f"--policy {policy}: the folder has no {POLICY_FILE}; pass a folder written "
                "by `python tools/ship_policy.py RUN_DIR`")
        return path
    if not checkpoint:
        raise CheckpointError("pass --checkpoint RUN/model_N.pt or --policy policies/<Task>")
    return Path(checkpoint)


def latest_checkpoint(run_dir: Path) -> Path | None:
    """A shipped policy's ``policy.pt``, else the run's highest ``model_N.pt`` (None if the
    folder has neither)."""
    if (run_dir / POLICY_FILE).is_file():
        return run_dir / POLICY_FILE
    models = [p for p in run_dir.glob("model_*.pt") if p.stem.split("_")[1].isdigit()]
    return max(models, key=lambda p: int(p.stem.split("_")[1])) if models else None


def read_run(checkpoint: str | Path, flag: str = "--checkpoint") -> dict[str, Any]:
    """The ``run.json`` of the run ``checkpoint`` belongs to, after checking that the file
    is a readable checkpoint of that run's (registered) task. ``flag`` names the option the
    path came from in the error lines."""
    ckpt = Path(checkpoint)
    run = read_run_record(ckpt, flag)
    run_json = ckpt.parent / RUN_FILE
    # torch and rsl-rl only now: the errors above answer at once
    from contactmimic.rl.runner import check_checkpoint_task

    check_checkpoint_task(ckpt, run["task"])  # truncated or foreign: before the env
    options = run.get("task_options")
    if isinstance(options, dict) and options.get("clip"):
        clip = Path(options["clip"])
        if not clip.is_absolute():  # a shipped folder's own copy (rl/ship.py)
            options["clip"] = str(run_json.parent / clip)
        if not Path(options["clip"]).is_file():
            raise CheckpointError(
                f"{run_json}: the clip it was trained on, {options['clip']}, is missing; "
                "put the clip there, or ship the run with tools/ship_policy.py, which copies "
                "it into the policy folder")
    return run


def read_run_record(ckpt: Path, flag: str = "--checkpoint") -> dict[str, Any]:
    """``read_run``'s checks that need no torch (the file is there, its run's ``run.json``
    readable and its task registered), and that record."""
    from contactmimic.registry import get_task

    if ckpt.is_dir():
        raise CheckpointError(f"{flag} {ckpt} is a folder; pass a checkpoint file in it "
                              "(model_N.pt or resume.pt of a cm-train run folder)")
    if not ckpt.is_file():
        raise CheckpointError(f"{flag} {ckpt} not found: no such checkpoint file; pass a "
                              "model_N.pt or resume.pt of a cm-train run folder, or a "
                              "policies/<Task> folder")
    run_json = ckpt.parent / RUN_FILE
    if not run_json.is_file():
        # a file that is no checkpoint at all (e.g. truncated) is the first thing to fix
        from contactmimic.rl.runner import read_checkpoint

        read_checkpoint(ckpt)
        raise CheckpointError(
            f"{flag} {ckpt}: no {RUN_FILE} beside it; pass a file inside a cm-train run "
            "folder (model_N.pt or resume.pt) or a shipped policies/<Task> folder")
    try:
        run = json.loads(run_json.read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{run_json} is not readable JSON ({exc}); restore it from the "
                              "run folder cm-train wrote") from exc
    if not isinstance(run, dict) or not isinstance(run.get("task"), str):
        raise CheckpointError(f"{run_json} names no task; it is not a cm-train run.json")
    get_task(run["task"])  # an unknown task first: it is what the user has to fix
    return run


@dataclass(frozen=True)
class PlaySettings:
    """How the env a policy is loaded into differs from the training env."""

    num_envs: int = 1
    terminations: bool = True
    """False: failures do not end episodes (time-outs still do)."""
    obs_noise: bool = True
    """False: no observation noise (evaluation tables and the viewer)."""
    interval_events: bool = False
    """True: keep the interval events (pushes) of training."""
    seed: int | None = None
    """The env's seed (None: the task's)."""
    physics: str | None = None
    """Who runs the physics (``SimCfg.physics``); None: the device's default (MuJoCo's C
    library on the CPU, mujoco-warp on CUDA)."""
    threads: int | None = None
    """Threads stepping the worlds with physics "mujoco" (None: the cores)."""


def env_cfg_for_run(spec: TaskSpec, run: dict[str, Any],
                    settings: PlaySettings | None = None) -> Any:
    """The task's env config with the overrides ``cm-train`` recorded in the run's
    ``run.json`` (so the env is the scene the policy was trained in: the same contact and
    constraint buffers), changed as ``settings`` say (none: the training env)."""
    cfg = spec.env_cfg(**dict(run.get("task_options") or {}))  # e.g. Contact-Clip's --clip
    if run.get("contacts_per_world"):
        cfg.sim.contacts_per_world = int(run["contacts_per_world"])
    if run.get("constraints_per_world"):
        cfg.sim.constraints_per_world = int(run["constraints_per_world"])
    if settings is None:
        return cfg
    if settings.seed is not None:
        cfg.seed = settings.seed
    if not settings.interval_events:
        cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    if not settings.terminations:
        cfg.terminations = {k: v for k, v in cfg.terminations.items() if v.time_out}
    if not settings.obs_noise:
        for group in cfg.observations.values():
            group.enable_corruption = False
    return cfg


@dataclass
class LoadedPolicy:
    """A policy in the env it was trained for."""

    checkpoint: Path
    run: dict[str, Any]
    spec: TaskSpec
    env: ManagerBasedRLEnv
    runner: ContactMimicRunner
    policy: Callable[[TensorDict], Tensor]
    """The deterministic inference function: observations -> actions."""

    @property
    def actor(self) -> Any:
        """The actor module (with its normaliser), for export and probing."""
        return self.runner.alg.get_policy()

    @property
    def iterations(self) -> int:
        """PPO iterations the policy was trained for."""
        return int(self.runner.current_learning_iteration)


def load_policy(checkpoint: str | Path, device: str,
                settings: PlaySettings = PlaySettings(),
                configure: Callable[[Any], None] | None = None) -> LoadedPolicy:
    """``checkpoint`` (a run's ``model_N.pt`` / ``resume.pt`` or a shipped ``policy.pt``)
    with its env, built on ``device`` (warp already initialised) from the run's
    ``run.json`` and ``settings``; ``configure`` may edit the env config last."""
    from contactmimic.registry import get_task
    from contactmimic.rl.runner import ContactMimicRunner

    ckpt = Path(checkpoint)
    run = read_run(ckpt)
    spec = get_task(run["task"])
    cfg = env_cfg_for_run(spec, run, settings)
    cfg.sim.physics, cfg.sim.threads = settings.physics, settings.threads
    if configure is not None:
        configure(cfg)
    env = spec.make_env(cfg, num_envs=settings.num_envs, device=device)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints its model summaries
        runner = ContactMimicRunner(env, spec.runner_cfg().to_rsl_rl(), log_dir=None,
                                    device=device)
    runner.task_name = spec.name
    try:
        runner.load(str(ckpt), map_location=device)
    except CheckpointError as exc:
        raise CheckpointError(
            f"checkpoint {ckpt} does not fit task {spec.name}: {exc}; a policy trained with "
            f"another observation layout must be retrained (cm-train --task {spec.name})"
        ) from exc
    policy = runner.get_inference_policy(device=device)
    return LoadedPolicy(checkpoint=ckpt, run=run, spec=spec, env=env, runner=runner,
                        policy=policy)
