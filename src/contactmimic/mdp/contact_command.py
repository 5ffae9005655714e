"""Contact-conditioned motion command: the motion command plus the reference contact
labels c̄[t, b, p], the object in the scene, and the per-episode augmentations of the paper
(section 3.2): label flip, object removal, inflated-geometry (far) keypoints and their
composition with the flip.

Per episode (at reset) each world draws: ``removed`` with p_remove (object parked out of
reach, every label 0); otherwise ``far`` with p_far (the far clip's keypoints) and ``flip``
with p_flip. The task labels (target bodies x target parts) are on for near keypoints and
off for far ones, and the flip swaps that: near + flip = label off, far + flip = label on
(the original clip's task labels on the far keypoints).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.errors import ClipFormatError, ContactMimicError
from contactmimic.mdp.motion_command import MotionCommand

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

VARIANTS = ("near_on", "near_off", "far_off", "far_on", "removed")


class ContactMotionCommand(MotionCommand):
    def __init__(
        self,
        env: ManagerBasedRLEnv,
        clip_path: str,
        far_clip_path: str | None = None,
        p_remove: float = 0.0,
        p_flip: float = 0.0,
        p_far: float = 0.0,
        **motion: Any,
    ) -> None:
        extra = (far_clip_path,) if far_clip_path else ()
        super().__init__(env, clip_path, extra_clip_paths=extra, **motion)
        clip = self.clip
        if clip.contact_labels is None or env.object is None:
            raise ClipFormatError(
                f"clip {clip_path} has no contact labels or the task no object "
                "(EnvCfg.object); contact tasks need a clip from tools/make_clips.py"
            )
        self.object = env.object
        """The object entity (``sim/object_view.py``): pose, parking, contacts."""
        dev = self.device
        for c, path in zip(self.clips, (clip_path, *extra), strict=True):
            self.object.check_label_axes(c.contact_body_names, c.object_part_names, f"clip {path}")
        parts = list(clip.object_part_names)
        self.part_names = tuple(parts)
        self.body_names = tuple(clip.contact_body_names)
        labels = np.concatenate([c.contact_labels for c in self.clips])  # (C*T, B, P)
        self.ref_labels = torch.as_tensor(labels, dtype=torch.float32, device=dev)
        self.orig_labels = self.ref_labels[: self.num_frames]
        task = torch.zeros(len(self.body_names), len(parts), device=dev)
        for b in clip.metadata["target_bodies"]:
            for p in clip.metadata["target_parts"]:
                task[self.body_names.index(b), parts.index(p)] = 1.0
        self.task_mask = task
        self.p_remove, self.p_flip = p_remove, p_flip
        self.p_far = p_far if far_clip_path else 0.0
        n = self.num_envs
        self.removed = torch.zeros(n, dtype=torch.bool, device=dev)
        self.flip = torch.zeros(n, dtype=torch.bool, device=dev)
        self.override = torch.full((n, len(self.body_names)), -1.0, device=dev)
        """Test-time per-body command override: -1 follow the clip, 0 off, 1 on."""
        poses = clip.object_pose
        if poses is None:
            poses = np.tile(self.object.default_pose.cpu().numpy(), (clip.num_frames, 1))
        # The far clip routes the robot around the object, so the object never moves there:
        # it rests where the motion starts. Stacked like the other reference arrays, so a
        # world's object starts where the trajectory it follows has it.
        rest = np.tile(poses[:1], (clip.num_frames, 1))
        stacked = np.concatenate([poses] + [rest] * (len(self.clips) - 1))
        self.ref_object_pose = torch.as_tensor(stacked, dtype=torch.float32, device=dev)
        """(C * T, 7) object pose (position, quaternion w, x, y, z) per clip and frame."""
        for v in VARIANTS:
            self.metrics[f"variant_{v}"] = torch.zeros(n, device=dev)

    # ------------------------------------------------------------------ labels
    @property
    def target_labels(self) -> torch.Tensor:
        """(N, B, P) the commanded c̄ this step, augmentations applied."""
        labels = self.ref_labels[self.frame]
        on = (self.clip_index == 0) ^ self.flip  # task labels on: near xor flip
        task = self.orig_labels[self.time_steps] * self.task_mask * on[:, None, None].float()
        out = labels * (1.0 - self.task_mask) + task
        out = out * (~self.removed)[:, None, None].float()
        keep = self.override < 0  # (N, B)
        forced = self.override.clamp(min=0.0)[:, :, None] * self.task_mask[None]
        return torch.where(keep[:, :, None], out, forced.expand_as(out))

    @property
    def contact_command(self) -> torch.Tensor:
        """(N, B) the conditioning vector c̄[t, b] = max over parts."""
        return self.target_labels.amax(dim=-1)

    # ------------------------------------------------------------------ object
    @property
    def object_pose_w(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.object.pose_w

    def _write_object(self, env_mask: torch.Tensor) -> None:
        """Object state of the worlds in ``env_mask``: the pose the followed trajectory has
        at the current frame (at rest), or parked when removed."""
        self.object.write_pose_or_park(env_mask, self.ref_object_pose[self.frame], self.removed)

    # ------------------------------------------------------------------ resets
    def _resample(self, env_mask: torch.Tensor) -> None:
        n, dev = self.num_envs, self.device
        removed = torch.rand(n, device=dev) < self.p_remove
        far = (torch.rand(n, device=dev) < self.p_far) & ~removed
        flip = (torch.rand(n, device=dev) < self.p_flip) & ~removed
        self.removed.copy_(torch.where(env_mask, removed, self.removed))
        self.flip.copy_(torch.where(env_mask, flip, self.flip))
        self.clip_index.copy_(torch.where(env_mask, far.long(), self.clip_index))
        super()._resample(env_mask)
        self._write_object(env_mask)
        near = self.clip_index == 0
        kinds = {
            "near_on": near & ~self.flip,
            "near_off": near & self.flip,
            "far_off": ~near & ~self.flip,
            "far_on": ~near & self.flip,
        }
        for k, v in kinds.items():
            self.metrics[f"variant_{k}"].copy_((v & ~self.removed).float())
        self.metrics["variant_removed"].copy_(self.removed.float())

    def start_episode(self, env_mask: torch.Tensor, frame: int = 0, far: bool = False,
                      flip: bool = False, removed: bool = False) -> None:
        """Put the worlds in ``env_mask`` at ``frame`` of one trajectory set (evaluation:
        near/far keypoints x label on/off, or the object removed), exactly on the reference
        (no reset noise). The caller then refreshes kinematics (``eval.rollout`` does)."""
        if far and self.num_clips < 2:
            raise ContactMimicError("this task has no far (inflated-geometry) clip")
        m = env_mask
        self.clip_index.copy_(torch.where(m, int(far), self.clip_index))
        self.flip.copy_(torch.where(m, flip, self.flip))
        self.removed.copy_(torch.where(m, removed, self.removed))
        self.start_at(m, frame)
        self._write_object(m)

    def switch_trajectory(self, env_mask: torch.Tensor, far: bool, removed: bool) -> None:
        """Mid-episode (the viewer): follow the near or far keypoints from the same time
        step, and park or restore the object, without moving the robot. A restored object
        goes where the followed trajectory has it now. The caller then refreshes
        kinematics (``env.refresh_after_state_write``)."""
        if far and self.num_clips < 2:
            raise ContactMimicError("this task has no far (inflated-geometry) clip")
        m = env_mask
        self.clip_index.copy_(torch.where(m, int(far), self.clip_index))
        self.refresh_frame()
        moved = m & (self.removed != removed)
        self.removed.copy_(torch.where(m, removed, self.removed))
        self._write_object(moved)

    @property
    def num_clips(self) -> int:
        return len(self.clips)

    def set_contact_override(
        self, value: float | None, bodies: Sequence[str] | None = None
    ) -> None:
        """Test time: force the task labels of ``bodies`` (default all task bodies) on (1)
        or off (0); None follows the clip again."""
        bodies = list(bodies or self.body_names)
        unknown = [b for b in bodies if b not in self.body_names]
        if unknown:
            raise ContactMimicError(
                f"unknown contact bodies {unknown}; choose from {', '.join(self.body_names)}")
        idx = [self.body_names.index(b) for b in bodies]
        self.override[:, idx] = -1.0 if value is None else float(value)
