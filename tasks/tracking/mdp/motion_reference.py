"""A motion command's reference on device: the clips it follows, their arrays stacked along
time (row = clip offset + time step), and how a clip is loaded for the env's policy rate."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from contactmimic.errors import ClipFormatError
from contactmimic.motion.clip import MotionClip, load_clip, resolve_clip_path

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def load_motion_clip(path: str, env: ManagerBasedRLEnv) -> MotionClip:
    """The clip at ``path``, checked against the env's robot joints and policy rate."""
    clip = load_clip(resolve_clip_path(path), expected_joint_names=env.robot.joint_names)
    if abs(clip.fps * env.step_dt - 1.0) > 1e-6:
        raise ClipFormatError(
            f"clip {path}: {clip.fps:g} fps but the policy runs at "
            f"{1.0 / env.step_dt:g} Hz; resample the clip to {1.0 / env.step_dt:g} fps")
    return clip


@dataclass
class MotionReference:
    """Every clip a command follows and their reference arrays, stacked along time: (rows,
    ...) each, the tracked bodies' in observation order, the anchor's and the root's."""

    clips: list[MotionClip]
    joint_pos: torch.Tensor
    joint_vel: torch.Tensor
    body_pos: torch.Tensor
    body_quat: torch.Tensor
    body_lin_vel: torch.Tensor
    body_ang_vel: torch.Tensor
    anchor_pos: torch.Tensor
    anchor_quat: torch.Tensor
    root_pos: torch.Tensor
    root_quat: torch.Tensor
    root_lin_vel: torch.Tensor
    root_ang_vel: torch.Tensor


def check_variants(clip: MotionClip, path: str, variants: Sequence[MotionClip],
                   variant_paths: Sequence[str]) -> None:
    """One error line when a variant of ``clip`` is not of the same keypoint track."""
    for other, other_path in zip(variants, variant_paths, strict=True):
        if other.num_frames != clip.num_frames or other.body_names != clip.body_names:
            raise ClipFormatError(
                f"clip {other_path}: {other.num_frames} frames / {len(other.body_names)} "
                f"bodies but {path} has {clip.num_frames} / {len(clip.body_names)}; variants "
                "of one motion must come from the same keypoint track (tools/make_clips.py)")


def stack_clips(clips: list[MotionClip], body_names: Sequence[str], anchor_body: str,
                root_body: str, device: torch.device | str) -> MotionReference:
    """The reference of ``clips`` (of one body layout: the first's indices serve all)."""
    first = clips[0]

    def t(get: Callable[[MotionClip], np.ndarray]) -> torch.Tensor:
        """One field of every clip, stacked along time: (C * T, ...)."""
        return torch.as_tensor(np.concatenate([get(c) for c in clips]),
                               dtype=torch.float32, device=device)

    idx = first.body_indices(list(body_names))
    anchor = first.body_indices([anchor_body])[0]
    root = first.body_indices([root_body])[0]
    return MotionReference(
        clips=clips, joint_pos=t(lambda c: c.joint_pos), joint_vel=t(lambda c: c.joint_vel),
        body_pos=t(lambda c: c.body_pos_w[:, idx]), body_quat=t(lambda c: c.body_quat_w[:, idx]),
        body_lin_vel=t(lambda c: c.body_lin_vel_w[:, idx]),
        body_ang_vel=t(lambda c: c.body_ang_vel_w[:, idx]),
        anchor_pos=t(lambda c: c.body_pos_w[:, anchor]),
        anchor_quat=t(lambda c: c.body_quat_w[:, anchor]),
        root_pos=t(lambda c: c.body_pos_w[:, root]), root_quat=t(lambda c: c.body_quat_w[:, root]),
        root_lin_vel=t(lambda c: c.body_lin_vel_w[:, root]),
        root_ang_vel=t(lambda c: c.body_ang_vel_w[:, root]))
