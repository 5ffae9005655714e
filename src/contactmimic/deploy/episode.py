"""One deploy-check episode: the ONNX policy at the control rate on ``DeployPlant``, the
contact label following a schedule, recorded as ``eval.metrics.Rollout`` so the paper's
metrics are computed exactly as ``cm-eval`` computes them."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contactmimic.deploy.contract import DeployContractError, PolicyContract
from contactmimic.deploy.inputs import (  # noqa: F401  (re-exported: the check's API)
    LABEL_MODES,
    LabelSchedule,
    OnnxPolicy,
    check_toggles,
    parse_toggle,
)
from contactmimic.deploy.observation import (
    GRAVITY_W,
    ObservationBuilder,
    ObservationInputs,
    rotate_inverse,
)
from contactmimic.deploy.plant import DeployPlant
from contactmimic.errors import ContactMimicError
from contactmimic.eval.metrics import Rollout
from contactmimic.motion.clip import MotionClip

EVAL_SET = {"clip": "near_on", "off": "near_off"}
"""The cm-eval set each label mode reproduces (``on`` has none)."""


def schedule_labels(clip: MotionClip, task_mask: np.ndarray, mode: str, frame: int) -> np.ndarray:
    """(B, P) the commanded labels of ``mode`` at ``frame``."""
    labels = clip.contact_labels[min(frame, clip.num_frames - 1)].astype(np.float32) \
        if clip.contact_labels is not None else np.zeros_like(task_mask)
    if mode == "on":
        return task_mask.copy()
    if mode == "off":
        return labels * (1.0 - task_mask)
    return labels


@dataclass
class EpisodeLog:
    """What one episode recorded, per control step after the physics."""

    force: list[np.ndarray] = field(default_factory=list)
    body_pos: list[np.ndarray] = field(default_factory=list)
    ref_body_pos: list[np.ndarray] = field(default_factory=list)
    object_pos: list[np.ndarray] = field(default_factory=list)
    failed: bool = False
    failure: str = ""


def failure_reason(contract: PolicyContract, builder: ObservationBuilder, plant: DeployPlant,
                   frame: int) -> str:
    """The first of the contract's failure rules the state breaks ('' if none): anchor
    height, anchor tilt (z of gravity in the anchor frame) and listed body heights, each
    against the reference of ``frame``."""
    f = contract.failure
    t = min(frame, builder.num_frames - 1)
    pos, quat = builder.anchor_pose(plant.data)
    if "anchor_height_m" in f and abs(builder.ref_anchor_pos[t, 2] - pos[2]) > f["anchor_height_m"]:
        return "anchor height"
    if "anchor_gravity_z" in f:
        ref = rotate_inverse(builder.ref_anchor_quat[t], GRAVITY_W)[2]
        if abs(ref - rotate_inverse(quat, GRAVITY_W)[2]) > f["anchor_gravity_z"]:
            return "anchor orientation"
    if "body_height_m" in f:
        names = list(contract.keypoint_bodies)
        idx = [names.index(b) for b in f.get("body_height_bodies", [])]
        ref, _ = builder.reference_around_robot(plant.data, frame)
        robot = plant.data.xpos[builder.addr.keypoints[idx]]
        if (np.abs(ref[idx, 2] - robot[:, 2]) > f["body_height_m"]).any():
            return "body height"
    return ""


def run_episode(contract: PolicyContract, plant: DeployPlant, builder: ObservationBuilder,
                policy: Callable[[np.ndarray], np.ndarray], clip: MotionClip,
                schedule: LabelSchedule, max_steps: int | None = None,
                on_step: Callable[[int], None] | None = None) -> EpisodeLog:
    """Frame 0 to the clip's end (or ``max_steps``), stopping at the first failure."""
    steps = clip.num_frames - 1 if max_steps is None else min(max_steps, clip.num_frames - 1)
    contact = contract.contact
    mask = contact.task_mask() if contact is not None else None
    plant.place_on_reference(clip, 0, steps)
    builder.start_episode()
    last_action = np.zeros(contract.num_joints)
    log = EpisodeLog()
    for k in range(steps):
        command = None
        if mask is not None:
            mode = schedule.mode_at(k * contract.control_dt)
            command = schedule_labels(clip, mask, mode, k).max(-1)
        obs = builder.build(ObservationInputs(plant.data, k, last_action, command))
        action = policy(obs)
        plant.control_step(plant.targets_from_action(action))
        last_action = action
        frame = k + 1
        ref, _ = builder.reference_around_robot(plant.data, frame)
        log.ref_body_pos.append(ref)
        log.body_pos.append(np.array(plant.data.xpos[builder.addr.keypoints]))
        if contact is not None:
            log.force.append(plant.contact_force())
            pos = plant.object_pos()
            if pos is not None:
                log.object_pos.append(pos)
        if on_step is not None:
            on_step(k)
        reason = failure_reason(contract, builder, plant, frame)
        if reason and frame < clip.num_frames - 1:
            log.failed, log.failure = True, reason
            break
    return log


def to_rollout(contract: PolicyContract, logs: Sequence[EpisodeLog]) -> Rollout:
    """Episodes of possibly different lengths as one ``Rollout`` (alive masks the rest)."""
    if not logs:
        raise ContactMimicError("no episodes were run")
    n = max(len(e.body_pos) for e in logs)
    if n == 0:
        raise ContactMimicError("the episodes ran no steps; give --max-steps 1 or more")
    contact = contract.contact

    def stack(get: Callable[[EpisodeLog], list[np.ndarray]], like: np.ndarray) -> np.ndarray:
        out = np.zeros((n, len(logs), *like.shape))
        for e, log in enumerate(logs):
            rows = get(log)
            if rows:
                out[: len(rows), e] = np.stack(rows)
                out[len(rows):, e] = rows[-1]
        return out

    first = next(e for e in logs if e.body_pos)
    alive = np.zeros((n, len(logs)), dtype=bool)
    for e, log in enumerate(logs):
        alive[: len(log.body_pos), e] = True
    if contact is not None:
        force = stack(lambda e: e.force, first.force[0])
        target_parts = tuple(contact.parts.index(p) for p in contact.target_parts)
        has_object = first.object_pos and first.object_pos[0] is not None
        # Any: the stacked positions, or None without an object
        object_pos: Any = stack(lambda e: e.object_pos, first.object_pos[0]) \
            if has_object else None
        threshold = contact.threshold
    else:
        force = np.zeros((n, len(logs), 1, 1))
        target_parts, object_pos, threshold = (0,), None, 1.0
    pelvis = list(contract.keypoint_bodies).index(contract.root_body) \
        if contract.root_body in contract.keypoint_bodies else 0
    return Rollout(dt=contract.control_dt, alive=alive,
                   failed=np.array([e.failed for e in logs]), force=force,
                   target_parts=target_parts, body_pos=stack(lambda e: e.body_pos,
                                                             first.body_pos[0]),
                   ref_body_pos=stack(lambda e: e.ref_body_pos, first.ref_body_pos[0]),
                   pelvis_index=pelvis, key_torque=np.zeros((n, len(logs))),
                   object_pos=object_pos, threshold=threshold)


def check_policy_fits(contract: PolicyContract, session_inputs: int) -> None:
    if session_inputs != contract.obs_dim:
        raise DeployContractError(
            f"the ONNX graph takes {session_inputs} observation values but its metadata "
            f"describes {contract.obs_dim}; re-export the policy")
