"""How the reference itself scores on the contact rewards of its task.

A robot held exactly on the near reference with its labels as the clip has them should
score what a perfect policy scores: no "keep away" penalty (r_cd- = 0) and a label match
near 1. Held on the same reference with the task labels flipped (the flip augmentation:
same keypoints, contact commanded off), the contact it makes must cost it. A clip that
fails the first check teaches the policy to leave the reference; one that fails the second
cannot teach the label.

Every world starts exactly on one frame of the clip (no reset noise), its servos aimed at
that frame's joints. The distance term is scored on that pose; then the physics runs
``SETTLE_STEPS`` control steps for the contact terms, and a pair is in contact if it
touched in any of them: the retargeted reference rests contacts 1 mm off the object and
presses the task pairs 2 mm into their part (``retarget/pipeline.py``), so a pressed
contact touches at once (and may push the held robot off it: a backrest, a free box), a
resting one comes down onto it within a few tens of milliseconds. The terms are evaluated
as the reward manager does (``mdp/contact_math.py``, the task's mode, d(b, p) from the
body origin).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_protocols import ContactReference
from contactmimic.mdp import contact_math
from contactmimic.sim.contact_array import DISTANCE_KINDS, DistanceKind

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


@dataclass(frozen=True)
class ReferenceScore:
    task: str
    frames: int
    """Frames of the clip evaluated (evenly spread, first and last included)."""
    label_match: float
    """Mean r_lm on the near reference, labels as the clip has them."""
    distance_penalty: float
    """Mean r_cd- (<= 0) of the reference pose: the share of unlabelled pairs whose body
    origin is closer than delta to the part."""
    flipped_frames: int
    """Distinct frames with a task label on that the flip was judged on (evenly spread
    over the clip's task contact; 0: the clip has none)."""
    flipped_label_match: float
    """Mean r_lm over the task pairs on those frames with the task labels flipped off."""
    on_label_match: float
    """Mean r_lm over the task pairs on the same frames with the labels on."""

    @property
    def passes(self) -> bool:
        """r_cd- = 0 and r_lm >= 0.9 on the reference; the flip penalised."""
        return (self.distance_penalty == 0.0 and self.label_match >= 0.9
                and (self.flipped_frames == 0
                     or self.flipped_label_match < self.on_label_match))

    def row(self) -> str:
        flip = (f"{self.flipped_label_match:.3f} (on {self.on_label_match:.3f}, "
                f"{self.flipped_frames} frames)" if self.flipped_frames else "-")
        return (f"| {self.task} | {self.frames} | {self.label_match:.3f} | "
                f"{self.distance_penalty:.3f} | {flip} | {'yes' if self.passes else 'NO'} |")


TABLE_HEAD = ("| task | frames | label match (>= 0.9) | r_cd- (= 0) | task-pair label match, "
              "task labels flipped | passes |\n|---|---|---|---|---|---|")


def _reward_params(
    env: ManagerBasedRLEnv, task: str
) -> tuple[str, float, float, DistanceKind, str]:
    if not {"contact_label_match", "contact_distance"} <= set(env.cfg.rewards):
        raise ContactMimicError(
            f"{task} has no contact rewards to score its reference on; pick a ContactMimic "
            "task (not a -Keypoint-Only one)")
    lm = env.cfg.rewards["contact_label_match"].params
    cd = env.cfg.rewards["contact_distance"].params
    kind = cd.get("distance", "origin")
    if kind not in DISTANCE_KINDS:
        raise ContactMimicError(
            f"{task}: contact_distance has distance {kind!r}; use one of "
            f"{', '.join(DISTANCE_KINDS)}")
    return (lm.get("mode", "balanced"), float(lm.get("fp_weight", 1.0)),
            float(cd.get("delta", 0.05)), cast(DistanceKind, kind), lm.get("over", "pair"))


SETTLE_STEPS = 3
"""Control steps (0.06 s at 50 Hz) a held reference pose gets to come to rest: a body 8 mm
above a surface falls onto it in 40 ms."""


def hold_on_reference(env: ManagerBasedRLEnv, frames: np.ndarray, flip: np.ndarray,
                      settle_steps: int = SETTLE_STEPS) -> None:
    """World i exactly on ``frames[i]`` of the near clip (``flip[i]``: task labels off),
    servos at the reference joints, then ``settle_steps`` control steps of physics."""
    cmd = env.command_manager.find(ContactReference)
    env.reset()
    for f in np.unique(frames):
        for fl in (False, True):
            worlds = torch.as_tensor((frames == f) & (flip == fl), device=env.device)
            if worlds.any():
                cmd.start_episode(worlds, int(f), flip=fl)
    env.refresh_after_state_write(torch.ones(env.num_envs, dtype=torch.bool, device=env.device))
    env.robot.set_joint_targets(cmd.joint_pos)
    settle(env, settle_steps)


def touched_while_held(env: ManagerBasedRLEnv, steps: int = SETTLE_STEPS) -> torch.Tensor:
    """(N, B, P) the pairs in contact (|F| > 1 N) after any of ``steps`` control steps of
    holding: a contact the reference presses into touches in the first step (and may push
    the held robot off it), one that rests a millimetre off comes down onto it later."""
    contacts = env.scene.contacts
    if contacts is None:
        raise ContactMimicError("the scene has no objects to touch; score a contact task")
    touched = torch.zeros_like(contacts.in_contact())
    for _ in range(steps):
        env.sim.step()
        touched |= contacts.in_contact()
    return touched


def settle(env: ManagerBasedRLEnv, steps: int = SETTLE_STEPS) -> None:
    """``steps`` control steps of physics with the servo targets as they are."""
    for _ in range(steps):
        env.sim.step()


def score_reference(env: ManagerBasedRLEnv, task: str) -> ReferenceScore:
    """Score the near reference of ``env``'s clip on its contact rewards. ``env`` is the
    task's env (no pushes, no terminations) with 3 n worlds (``reference_env``): the first
    n hold n evenly spread frames of the clip with its labels (label match, keep-away
    penalty), the next n hold n evenly spread frames of those with a task label on, with
    the labels on, and the last n the same frames with the task labels flipped (the flip
    is judged where it changes the command, however short the task contact is)."""
    cmd = env.command_manager.find(ContactReference)
    n = env.num_envs // 3
    frames = np.linspace(0, cmd.num_frames - 1, n).round().astype(int)
    task_on = ((cmd.orig_labels * cmd.task_mask).flatten(1).amax(1) > 0).cpu().numpy()
    on_frames = np.flatnonzero(task_on)
    k = len(on_frames)
    task_frames = on_frames[np.linspace(0, k - 1, n).round().astype(int)] if k else frames
    flip = np.repeat([False, False, True], n)
    mode, fp_weight, delta, kind, over = _reward_params(env, task)
    # the distance term is a function of the pose: scored on the reference pose itself
    hold_on_reference(env, np.concatenate((frames, task_frames, task_frames)), flip,
                      settle_steps=0)
    distance = cmd.contacts.distance(kind)
    penalty = contact_math.distance_penalty(cmd.target_labels, distance, delta)
    # contact needs force: a pair is in contact if it touches in any step of the hold
    actual = touched_while_held(env)
    target = cmd.target_labels
    match = contact_math.body_label_match if over == "body" else contact_math.label_match
    lm = match(target, actual, mode=mode, fp_weight=fp_weight)  # as the reward computes it
    # the flip is judged on the task pairs, where it changes the command: over all pairs
    # one false positive among ~40 true negatives hardly moves a balanced accuracy
    task_lm = contact_math.label_match(target, actual, mode=mode, fp_weight=fp_weight,
                                       valid=cmd.task_mask > 0)
    on, off = task_lm[n:2 * n], task_lm[2 * n:]
    return ReferenceScore(
        task=task, frames=n,
        label_match=float(lm[:n].mean()), distance_penalty=float(penalty[:n].mean()),
        flipped_frames=len(np.unique(task_frames)) if k else 0,
        flipped_label_match=float(off.mean()) if k else float("nan"),
        on_label_match=float(on.mean()) if k else float("nan"))


def reference_env(
    task: str, frames: int = 16, device: str = "cpu", **options: Any  # Any: the task's options
) -> ManagerBasedRLEnv:
    """The task's env for ``score_reference``: 3 x ``frames`` worlds, no pushes, no
    terminations (a held robot must not be reset)."""
    from contactmimic.registry import get_task

    spec = get_task(task)
    cfg = spec.env_cfg(**options)
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    cfg.terminations = {}
    return spec.make_env(cfg, num_envs=3 * frames, device=device)
