"""The on/off contact check of a training run (``cm-train --eval-interval N``).

Every N iterations, and after the last iteration of each training piece (its normal end, or
a stop by SIGINT / SIGTERM once the checkpoint is saved), the deterministic policy runs the
trajectory sets ``near_on`` and ``near_off`` from frame 0 (``eval/rollout.py``) in a second,
small env built as ``cm-eval`` builds its env (no observation noise, no pushes). Both sets
share that env, half of its worlds each, so one rollout of the clip covers both: on a GPU a
step of a few dozen worlds costs about what a step of half as many does, and on the CPU the
step's fixed cost makes one rollout of 2W worlds cheaper than two of W as well
(docs/benchmarks.md).

The check leaves training as it was: the torch random state (CPU and the training device)
is forked and restored, the env is seeded the same way for every check (checks differ only
by the policy), the networks run in eval mode without gradients (rsl-rl's observation
normaliser learns only in ``update`` and only in train mode, so it stays as it was) and get
their train/eval mode back, and the training env's state is not touched.

Per set it reports the contact bodies, the impulse per step (N s), the failure rate and the
MPJPE (cm) of ``eval/metrics.py``, plus the on/off ratios of contact bodies and impulse
(``on_off_ratio``), to tensorboard under ``OnOffCheck/`` and as one entry of the run's
``run.json`` ``on_off_checks`` list.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_protocols import ContactReference, class_may_provide

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.registry import TaskSpec
    from contactmimic.rl.runner import ContactMimicRunner

CHECK_SETS = ("near_on", "near_off")
REPORTED = ("contact_bodies", "contact_impulse_Ns", "failure_rate", "mpjpe_cm")
"""The metrics of each set (``eval/metrics.py`` names), their means over the episodes."""
LOW_ROOT = "low_root_offset_cm"
"""Beside them: the root's height above the reference where it is lowest
(``eval.metrics.low_root_offset_cm``): with the label off, a policy that keeps off the seat
stays higher than with it on."""
TAG = "OnOffCheck"


@dataclass(frozen=True)
class OnOffCheckCfg:
    """When and how large the check is."""

    interval: int
    """Iterations between checks: at every iteration ``it`` with ``it % interval == 0``
    (as rsl-rl's saves), and after the last iteration of each training piece."""
    worlds_per_set: int = 16
    max_steps: int | None = None
    """Control steps of each episode (None: the whole clip)."""
    seed: int = 0
    """The check env's seed, the same at every check."""
    bodies_floor: float = 0.1
    """Least denominator of the contact-bodies ratio: one body touching a tenth of the
    steps."""
    impulse_floor_ns: float = 0.02
    """Least denominator of the impulse ratio: 1 N (the contact threshold) over one 0.02 s
    control step."""

    def record(self) -> dict[str, Any]:
        """The settings as ``run.json`` keeps them (a resumed run goes on with them)."""
        return {"interval": self.interval, "worlds_per_set": self.worlds_per_set,
                "max_steps": self.max_steps}


def on_off_ratio(on: float, off: float, floor: float) -> float:
    """``on / max(off, floor)``: how much more the label on makes than the label off. The
    floor keeps a policy that never touches with the label off (off = 0) finite; NaN if
    either side is."""
    if not (math.isfinite(on) and math.isfinite(off)):
        return math.nan
    return on / max(off, floor)


def require_contact_task(cfg: EnvCfg, task: str) -> None:
    """The check's sets need a contact command (its labels and the clip's object,
    ``ContactReference``): one error line, before anything is built, for a task without
    one."""
    if not any(class_may_provide(c.class_type, ContactReference) for c in cfg.commands.values()):
        raise ContactMimicError(
            f"--eval-interval needs a contact task; {task} has no contact command (the "
            "on/off check runs the near_on and near_off sets, which need its contact labels); "
            "leave --eval-interval out, or train a contact task such as Sit-And-Squat")


def build_check_env(spec: TaskSpec, run: dict[str, Any], cfg: OnOffCheckCfg,
                    device: str) -> ManagerBasedRLEnv:
    """The check's env: the run's scene (``run.json``'s task options and buffers) as
    ``cm-eval`` builds it, with ``2 * worlds_per_set`` worlds and the eager env step (it
    never replays the training env's CUDA graph). Built under a forked random state: the
    env seeds torch, and training must not see it."""
    from contactmimic.rl.policy_loader import PlaySettings, env_cfg_for_run

    env_cfg = env_cfg_for_run(spec, run, PlaySettings(obs_noise=False, seed=cfg.seed))
    env_cfg.sim.physics = "mujoco-warp"
    env_cfg.capture_step_graph = False
    with forked_random_state(device):
        return spec.make_env(env_cfg, num_envs=len(CHECK_SETS) * cfg.worlds_per_set,
                             device=device)


def check_key_joint(spec: TaskSpec, env: ManagerBasedRLEnv) -> str:
    """The joint whose torque the rollout records: the task's key joint, as ``cm-eval``
    chooses it (the check reports no torque, but records what ``cm-eval`` records)."""
    cmd = env.command_manager.find(ContactReference)
    return spec.clip_key_joint(cmd.clip.metadata)


@contextlib.contextmanager
def forked_random_state(device: str) -> Iterator[None]:
    """torch's random state of the CPU and of ``device`` (if a CUDA device) restored on
    exit."""
    devices = [torch.device(device)] if device.startswith("cuda") else []
    with torch.random.fork_rng(devices=devices, device_type="cuda"):
        yield


@contextlib.contextmanager
def networks_in_eval_mode(runner: ContactMimicRunner) -> Iterator[None]:
    """The algorithm's networks in eval mode, given back their train/eval mode on exit."""
    alg = runner.alg
    modules = [m for m in (alg.actor, alg.critic, getattr(alg, "rnd", None))
               if isinstance(m, torch.nn.Module)]
    modes = [m.training for m in modules]
    try:
        for m in modules:
            m.eval()
        yield
    finally:
        for m, mode in zip(modules, modes, strict=True):
            m.train(mode)


class OnOffCheck:
    """The check of one training process, called by ``ContactMimicRunner.learn`` after
    every finished iteration (``runner.iteration_end``)."""

    def __init__(self, cfg: OnOffCheckCfg, env: ManagerBasedRLEnv, runner: ContactMimicRunner,
                 key_joint: str, entries: list[dict[str, Any]] | None = None,
                 on_entry: Callable[[list[dict[str, Any]]], None] | None = None) -> None:
        """``entries``: those of the pieces before (a resumed run); ``on_entry`` is told
        of the list after each check (``cm-train`` writes it to ``run.json``)."""
        self.cfg = cfg
        self.env = env
        self.runner = runner
        self.key_joint = key_joint
        self.entries: list[dict[str, Any]] = list(entries or [])
        self.on_entry = on_entry
        self._checked: set[int] = set()

    def __call__(self, iteration: int, piece_end: bool) -> None:
        """Check ``iteration`` when due (each ``interval``, or ``piece_end``) and not yet
        checked."""
        if iteration in self._checked:
            return
        if piece_end or iteration % self.cfg.interval == 0:
            self.check(iteration)

    def check(self, iteration: int) -> dict[str, Any]:
        """Run the sets with the current policy; log, record and return the entry."""
        from contactmimic.eval.metrics import low_root_offset_cm, summarize
        from contactmimic.eval.rollout import run_sets, set_steps

        start = time.monotonic()
        actor = self.runner.alg.get_policy()
        with forked_random_state(self.env.device), networks_in_eval_mode(self.runner), \
                torch.inference_mode():
            torch.manual_seed(self.cfg.seed)
            rollouts = run_sets(self.env, actor, CHECK_SETS, self.key_joint,
                                max_steps=self.cfg.max_steps)
        sets = {}
        for name, rollout in rollouts.items():
            summary = summarize(rollout)
            sets[name] = {k: _finite(summary[k]["mean"]) for k in REPORTED}
            offset = low_root_offset_cm(rollout)
            sets[name][LOW_ROOT] = _finite(float(np.nanmean(offset)) if np.isfinite(offset).any()
                                           else math.nan)
        cmd = self.env.command_manager.find(ContactReference)
        steps = set_steps(cmd, self.cfg.max_steps)
        entry = {"iteration": iteration, "wall_s": round(time.monotonic() - start, 2),
                 "worlds_per_set": self.cfg.worlds_per_set, "steps": steps,
                 "steps_run": int(next(iter(rollouts.values())).alive.shape[0]), **sets,
                 "on_off_ratio": self._ratios(sets["near_on"], sets["near_off"])}
        self._checked.add(iteration)
        self.entries.append(entry)
        self._log(entry)
        if self.on_entry is not None:
            self.on_entry(self.entries)
        print(summary_line(entry), flush=True)
        return entry

    def _ratios(self, on: dict[str, float | None], off: dict[str, float | None]
                ) -> dict[str, float | None]:
        floors = {"contact_bodies": self.cfg.bodies_floor,
                  "contact_impulse_Ns": self.cfg.impulse_floor_ns}
        return {k: _finite(on_off_ratio(_number(on[k]), _number(off[k]), floor))
                for k, floor in floors.items()}

    def _log(self, entry: dict[str, Any]) -> None:
        writer = self.runner.logger.writer
        if writer is None:
            return
        it = entry["iteration"]
        for group in (*CHECK_SETS, "on_off_ratio"):
            for key, value in entry[group].items():
                if value is not None:
                    writer.add_scalar(f"{TAG}/{group}/{key}", value, it)
        writer.add_scalar(f"{TAG}/wall_s", entry["wall_s"], it)
        flush = getattr(writer, "flush", None)
        if callable(flush):
            flush()


def summary_line(entry: dict[str, Any]) -> str:
    """One line of an entry for the terminal."""
    on, off, ratio = entry["near_on"], entry["near_off"], entry["on_off_ratio"]

    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.2f}"

    return (f"on/off check it {entry['iteration'] + 1}: contact bodies {f(on['contact_bodies'])}"
            f" on / {f(off['contact_bodies'])} off (x{f(ratio['contact_bodies'])}), impulse "
            f"{f(on['contact_impulse_Ns'])} / {f(off['contact_impulse_Ns'])} N s "
            f"(x{f(ratio['contact_impulse_Ns'])}), failure {f(on['failure_rate'])} / "
            f"{f(off['failure_rate'])}, MPJPE {f(on['mpjpe_cm'])} / {f(off['mpjpe_cm'])} cm, "
            f"root at the lowest {f(on.get(LOW_ROOT))} / {f(off.get(LOW_ROOT))} cm "
            f"| {entry['wall_s']:.1f}s")


def _finite(value: float) -> float | None:
    """``value`` to 4 decimals; None for NaN (JSON has none: a metric without a counted
    step)."""
    return round(float(value), 4) if math.isfinite(value) else None


def _number(value: float | None) -> float:
    return math.nan if value is None else value
