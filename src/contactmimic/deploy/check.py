"""The deploy check: a shipped ``policy.onnx`` run in plain C MuJoCo from its files alone
(the ONNX file and its metadata, ``scene.xml``, the clip), under the nominal robot and each
perturbation asked for, with the paper's metrics beside ``cm-eval``'s for the same policy."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from contactmimic.deploy.contract import PolicyContract, parse_contract
from contactmimic.deploy.episode import (
    EVAL_SET,
    LabelSchedule,
    OnnxPolicy,
    check_policy_fits,
    run_episode,
    to_rollout,
)
from contactmimic.deploy.inputs import (  # noqa: F401  (re-exported: the check's API)
    PolicyFiles,
    resolve_files,
    resolve_onnx,
)
from contactmimic.deploy.observation import ObservationBuilder
from contactmimic.deploy.plant import DeployPlant, Perturbation
from contactmimic.errors import ContactMimicError
from contactmimic.eval.metrics import summarize
from contactmimic.motion.clip import MotionClip, load_clip

METRICS = (
    ("contact_bodies", "contact bodies"),
    ("contact_impulse_Ns", "impulse / step (N s)"),
    ("mpjpe_cm", "MPJPE (cm)"),
    ("failure_rate", "failure"),
    ("object_displacement_m", "object moved (m)"),
)


@dataclass
class DeployCheck:
    """Everything loaded once: policy, contract, clip; ``run`` makes a plant per
    perturbation and episode."""

    files: PolicyFiles
    policy: OnnxPolicy
    contract: PolicyContract
    clip: MotionClip
    pd_rate_hz: float = 1000.0

    @staticmethod
    def load(files: PolicyFiles, policy: OnnxPolicy, pd_rate_hz: float = 1000.0
             ) -> DeployCheck:
        """``policy`` is ``files.onnx`` under onnxruntime."""
        contract = parse_contract(policy.metadata)
        check_policy_fits(contract, int(policy.session.get_inputs()[0].shape[-1]))
        clip = load_clip(files.clip, expected_joint_names=contract.joint_names)
        if abs(clip.fps * contract.control_dt - 1.0) > 1e-6:
            raise ContactMimicError(f"clip {files.clip} has {clip.fps:g} fps but the policy runs "
                                    f"at {1.0 / contract.control_dt:g} Hz; use its own clip")
        return DeployCheck(files, policy, contract, clip, pd_rate_hz)

    def run(self, schedule: LabelSchedule, perturbation: Perturbation, episodes: int = 1,
            max_steps: int | None = None, seed: int = 0,
            on_step: Callable[[int], None] | None = None,
            plant_hook: Callable[[DeployPlant], None] | None = None) -> dict[str, Any]:
        logs = []
        for e in range(episodes):
            plant = DeployPlant(self.files.scene, self.contract, self.pd_rate_hz, perturbation,
                                seed=seed + e)
            if plant_hook is not None:
                plant_hook(plant)
            builder = ObservationBuilder(self.contract, plant.model, self.clip)
            logs.append(run_episode(self.contract, plant, builder, self.policy, self.clip,
                                    schedule, max_steps, on_step))
        result: dict[str, Any] = summarize(to_rollout(self.contract, logs))
        result["failures"] = [e.failure for e in logs if e.failed]
        result["steps"] = max(len(e.body_pos) for e in logs)
        result["episode_steps"] = [len(e.body_pos) for e in logs]
        result["steps_asked"] = self.steps(max_steps)
        return result

    def steps(self, max_steps: int | None = None) -> int:
        """Control steps of a whole episode: the clip's frames, or ``max_steps`` fewer."""
        whole = self.clip.num_frames - 1
        return whole if max_steps is None else min(max_steps, whole)


def eval_source(policy_dir: Path | None, path: Path | None) -> Path | None:
    """Where cm-eval's results for the policy are read from: ``--eval-json``, or the
    shipped folder's ``eval/results.json``."""
    return path or (policy_dir / "eval" / "results.json" if policy_dir else None)


def eval_results(policy_dir: Path | None, path: Path | None) -> dict[str, Any] | None:
    """cm-eval's results.json for the same policy (``eval_source``), or None."""
    p = eval_source(policy_dir, path)
    if p is None or not p.is_file():
        return None
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ContactMimicError(f"{p} is not cm-eval's JSON ({exc}); rerun cm-eval") from exc


def eval_physics(evaluation: dict[str, Any]) -> str:
    """The physics a cm-eval result records, as the deploy check's header names it."""
    physics = evaluation.get("physics")
    return f"physics {physics}" if physics else "physics not recorded in them"


def _cell(stats: dict[str, Any] | None, key: str) -> str:
    if not stats or key not in stats:
        return "-"
    v = stats[key]["mean"] if isinstance(stats[key], dict) else stats[key]
    return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.3g}"


def steps_cell(metrics: dict[str, Any]) -> str:
    """The steps the episodes ran of those asked for: ``61 of 400``, ``61-400 of 400``."""
    ran = metrics.get("episode_steps") or [metrics.get("steps", 0)]
    asked = metrics.get("steps_asked")
    span = f"{min(ran)}" if min(ran) == max(ran) else f"{min(ran)}-{max(ran)}"
    return span + (f" of {asked}" if asked is not None else "")


def ended_cell(metrics: dict[str, Any]) -> str:
    """Why the episodes ended: ``ran to the end``, ``failed: anchor height``, or
    ``2 of 8 failed: body height``."""
    failures = list(metrics.get("failures") or [])
    episodes = len(metrics.get("episode_steps") or [0])
    if not failures:
        return "ran to the end" if episodes == 1 else "all ran to the end"
    why = ", ".join(sorted(set(failures)))
    if episodes == 1:
        return f"failed: {why}"
    return f"{len(failures)} of {episodes} failed: {why}"


def eval_label(evaluation: dict[str, Any]) -> str:
    """Which cm-eval run a row comes from: its episodes per set and step cap."""
    n = evaluation.get("episodes", "?")
    cap = evaluation.get("max_steps")
    steps = "whole clip" if cap is None and "max_steps" in evaluation else (
        f"max {cap} steps" if cap is not None else "steps not recorded")
    return f"cm-eval ({n} episode{'' if n == 1 else 's'}, {steps})"


def report_table(rows: Sequence[dict[str, Any]], evaluation: dict[str, Any] | None) -> str:
    """One row per (perturbation, label schedule) of the deploy check, with the steps its
    episodes ran and why they ended, and cm-eval's row of the same trajectory set under it
    (labelled with that cm-eval run's episodes and step cap)."""
    head = ("| run | labels | steps | ended | " + " | ".join(label for _, label in METRICS)
            + " |")
    lines = [head, "|" + "---|" * (len(METRICS) + 4)]
    shown: set[str] = set()
    for r in rows:
        m = r["metrics"]
        cells = [steps_cell(m), ended_cell(m), *(_cell(m, k) for k, _ in METRICS)]
        lines.append(f"| deploy: {r['perturbation']} | {r['labels']} | " + " | ".join(cells) + " |")
        eval_set = EVAL_SET.get(r["labels"])
        if evaluation and eval_set and eval_set not in shown and eval_set in evaluation.get(
                "sets", {}):
            shown.add(eval_set)
            stats = evaluation["sets"][eval_set]
            cells = ["-", "-", *(_cell(stats, k) for k, _ in METRICS)]
            lines.append(f"| {eval_label(evaluation)} | {eval_set} | " + " | ".join(cells)
                         + " |")
    return "\n".join(lines)
