"""Contact-conditioned motion command: the motion command plus the reference contact
labels c̄[t, b, p], the object in the scene, and the per-episode augmentations of the paper
(section 3.2): label flip, object removal, inflated-geometry (far) keypoints and their
composition with the flip.

Per episode (at reset) each world draws: ``removed`` with p_remove (object parked out of
reach, every label 0); otherwise ``far`` with p_far (the keypoints of one far clip, the
variant drawn uniformly among the inflations given, e.g. 5 / 7.5 / 10 cm) and ``flip`` with
p_flip. The task labels (target bodies x target parts) are on for near keypoints and off
for far ones, and the flip swaps that: near + flip = label off, far + flip = label on (the
original clip's task labels on the far keypoints).

A share ``stand_ratio`` of the episodes are *stand* episodes (the authors' released sitting
config; the paper is silent): the world starts at frame 0 (the standing pose) with the
object in place and its reference held there for the whole episode, so the policy also
learns to stand still in the scene. Stand episodes take no other augmentation. A stand
episode lasts as long as the motion episode it replaces would: the start frame is drawn as
for a motion episode and the stand episode ends (a time-out) after the clip's frames left
from there. So stand worlds take ``stand_ratio`` of the env steps, as in the release, where
every world runs whole episodes (a motion world draws a new start at the clip's end instead
of ending); held for the whole 15 s episode instead, they would take about half of all steps
while a motion episode ends with its clip (``Kind/<kind>/step_share`` logs the shares).

The clips are stacked along time (``MotionCommand``): ``clip_index`` 0 is the original,
1..K the far variants in the order given. Evaluation and the viewer use one fixed variant,
``eval_far_index`` (the 7.5 cm one when present, else the middle one), so their numbers do
not depend on a draw.

The draw, the labels, the object placement and the statistics are the parts this command
shares with the motion-set command (``contact_command_base.py``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.errors import ClipFormatError, ContactMimicError
from contactmimic.managers.command_manager import CommandTerm
from contactmimic.managers.step_cache import shared
from contactmimic.sim.start_clearance import StartClearanceCfg
from contactmimic.tasks.contact.mdp.contact_command_base import ContactCommandBase
from contactmimic.tasks.contact.mdp.contact_labels import (
    commanded_labels,
    eval_far_variant,
    task_mask_of,
)
from contactmimic.tasks.contact.mdp.object_placement import ObjectPlacement
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommandCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def far_clip_paths(cfg: ContactMotionCommandCfg) -> tuple[str, ...]:
    """``cfg.far_clip_path`` as a tuple of paths (empty: no far clip)."""
    if cfg.far_clip_path is None:
        return ()
    if isinstance(cfg.far_clip_path, str):
        return (cfg.far_clip_path,)
    return tuple(cfg.far_clip_path)


class ContactMotionCommand(ContactCommandBase):
    """The contact command of one clip and its far variants."""

    def __init__(self, cfg: ContactMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        """``cfg.far_clip_path``: one far clip or several (its variants, e.g. one per
        inflation); each episode with far keypoints follows one of them."""
        super().__init__(dataclasses.replace(cfg, extra_clip_paths=far_clip_paths(cfg)), env)

    def _init_contact_clips(self, cfg: ContactMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        clip, dev, n = self.clip, self.device, self.num_envs
        contacts = env.scene.contacts
        if clip.contact_labels is None or contacts is None:
            raise ClipFormatError(
                f"clip {cfg.clip_path} has no contact labels or the task no object "
                "(SceneCfg.objects); contact tasks need a clip from tools/make_clips.py"
            )
        self.contacts = contacts
        name = clip.object_name if clip.object_name in env.scene else next(iter(env.scene))
        self.object = env.scene[name]
        removable = cfg.remove_objects
        if removable is None:
            removable = tuple(env.scene)
        for r in removable:
            env.scene[r]
        self.removable = tuple(removable)
        """The objects the removal augmentation parks (their labels then read 0)."""
        self.removal_columns = contacts.part_mask(self.removable).float()
        for c, path in zip(self.clips, (cfg.clip_path, *cfg.extra_clip_paths), strict=True):
            contacts.check_label_axes(c.contact_body_names, c.object_part_names, f"clip {path}")
        self.part_names = tuple(clip.object_part_names)
        self.body_names = tuple(clip.contact_body_names)
        labels = np.concatenate([c.contact_labels for c in self.clips])  # (C*T, B, P)
        self.ref_labels = torch.as_tensor(labels, dtype=torch.float32, device=dev)
        self.orig_labels = self.ref_labels[: self.num_frames]
        self.task_mask = task_mask_of(self.body_names, self.part_names,
                                      clip.metadata["target_bodies"],
                                      clip.metadata["target_parts"], dev)
        self.far_inflations_m = tuple(float(c.metadata.get("inflation_m", 0.0))
                                      for c in self.clips[1:])
        self.eval_far_index = (eval_far_variant(self.far_inflations_m) + 1
                               if self.far_inflations_m else 0)
        self.ref_object_pose = torch.as_tensor(self._object_track(), dtype=torch.float32,
                                               device=dev)
        self.clip_inflation = torch.tensor([0.0, *self.far_inflations_m], device=dev)
        self.motion = torch.zeros(n, dtype=torch.long, device=dev)
        self._num_far = torch.full((n,), len(self.clips) - 1, dtype=torch.long, device=dev)
        self.placement = ObjectPlacement.of_clip(tuple(env.scene.objects.values()), self.object,
                                                 self.ref_object_pose, self.removable)

    def _object_track(self) -> np.ndarray:
        """(C * T, 7) the moved object's pose per clip and frame. Each clip has its own
        track, so a world's object starts where the trajectory it follows has it. A far
        clip routes the robot around the object, so its track is the object at rest where
        the motion starts (tools/make_clips.py stores it; a far clip without one gets that
        rest pose)."""
        clip = self.clip
        poses = clip.object_pose
        if poses is None:
            poses = np.tile(self.object.default_pose.cpu().numpy(), (clip.num_frames, 1))
        rest = np.tile(poses[:1], (clip.num_frames, 1))
        return np.concatenate([poses] + [rest if c.object_pose is None else c.object_pose
                                         for c in self.clips[1:]])

    @property
    def num_clips(self) -> int:
        return len(self.clips)

    @property
    def far(self) -> torch.Tensor:
        """(N,) bool: the world follows far keypoints (clip_index 1..K)."""
        return self.clip_index > 0

    def _last_frames(self) -> torch.Tensor | int:
        return self.num_frames - 1

    @property
    def target_labels(self) -> torch.Tensor:
        """(N, B, P) the commanded c̄ this step, augmentations applied."""
        def build() -> torch.Tensor:
            removed = self.removed[:, None, None].float() * self.removal_columns
            return commanded_labels(
                self.ref_labels[self.frame], self.orig_labels[self.time_steps], self.task_mask,
                (self.clip_index == 0) ^ self.flip, removed, self.override)

        return shared(self, "target_labels", build)

    def _resample(self, env_mask: torch.Tensor) -> None:
        self._count_ends(env_mask)
        far, variant = self.draw.draw(env_mask, self._num_far)
        clip_index = torch.where(far, variant + 1, 0)
        torch.where(env_mask, clip_index, self.clip_index, out=self.clip_index)
        super()._resample(env_mask)
        self._place_and_count(env_mask)

    def _follow(self, env_mask: torch.Tensor, far: bool) -> None:
        index = self.eval_far_index if far else 0
        self.clip_index.masked_fill_(env_mask, index)


@dataclass(kw_only=True)
class ContactMotionCommandCfg(MotionCommandCfg):
    """``ContactMotionCommand``: the motion command's settings plus the far clips and the
    per-episode augmentation probabilities (paper section 3.2)."""

    class_type: type[CommandTerm] = ContactMotionCommand
    far_clip_path: str | Sequence[str] | None = None
    """The far (inflated-geometry) clip, or its variants; None: no far keypoints."""
    p_remove: float = 0.0
    p_flip: float = 0.0
    p_far: float = 0.0
    remove_objects: tuple[str, ...] | None = None
    """The objects the removal augmentation parks (None: all of the scene's)."""
    stand_ratio: float = 0.0
    """Share of the episodes that stand still at frame 0 with the object in place (the
    stand-still curriculum of the authors' release: 0.2 there; 0 turns it off)."""
    start_clearance: StartClearanceCfg = field(default_factory=StartClearanceCfg)
    """How reset worlds start clear of the objects (``sim/start_clearance.py``)."""

    def validate(self) -> None:
        super().validate()
        self.start_clearance.validate()
        for name in ("p_remove", "p_flip", "p_far", "stand_ratio"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ContactMimicError(
                    f"ContactMotionCommandCfg.{name} is {p}; a probability is in [0, 1]")

    @staticmethod
    def of(motion: MotionCommandCfg,
           **contact: Any) -> ContactMotionCommandCfg:  # Any: the contact fields, each its own type
        """The contact command of a motion command's settings (a tracking recipe)."""
        fields = {f.name: getattr(motion, f.name) for f in dataclasses.fields(MotionCommandCfg)
                  if f.name != "class_type"}
        return ContactMotionCommandCfg(**fields, **contact)
