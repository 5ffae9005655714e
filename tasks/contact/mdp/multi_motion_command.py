"""The contact command over a set of motions (one policy, several motions).

The clips of all motions (each motion's near clip, then its far variants) are packed along
time, without padding: clip c occupies rows ``clip_offset[c]`` to ``clip_offset[c] +
clip_length[c] - 1`` of every reference array, and a world's ``frame`` is its clip's offset
plus its time step. At reset each world draws its motion (uniform or failure-weighted),
then the episode kind as ``ContactMotionCommand`` does (``episode_draw.py``: stand, removed,
far, flip),
and its start frame from its motion's adaptive bins. With ``mix_contact_groups`` an
episode of a grouped motion may follow its own keypoints with its partner's labels
(``mixed``, probability ``mix_contact_prob``; no other augmentation).

Objects: the scene holds the entities of every motion (``mdp/motion_set.py``); a world's
motion places its objects and parks the others, and its contact arrays are its motion's
columns (``mdp/motion_contacts.py``), so labels, contacts and distances keep the widths of
one motion however many the set has.

Evaluation, playback and the viewer work on one motion at a time: ``focus_motion(name)``
makes every world draw that motion and points the single-motion attributes (``clip``,
``num_frames``, ``orig_labels``, ``task_mask``, ``eval_far_index``, ``object``) at it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_manager import CommandTerm
from contactmimic.managers.step_cache import shared
from contactmimic.tasks.contact.mdp.contact_command_base import ContactCommandBase
from contactmimic.tasks.contact.mdp.contact_labels import commanded_labels
from contactmimic.tasks.contact.mdp.episode_draw import EpisodeDraw
from contactmimic.tasks.contact.mdp.motion_contacts import MotionContacts
from contactmimic.tasks.contact.mdp.motion_stats import MotionStats
from contactmimic.tasks.contact.mdp.multi_motion_cfg import MultiMotionSettings, parse_mix_groups
from contactmimic.tasks.contact.mdp.multi_motion_pack import PackedMotions, pack_motions
from contactmimic.tasks.contact.mdp.object_placement import ObjectPlacement
from contactmimic.tasks.tracking.mdp.motion_reference import MotionReference, load_motion_clip

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommandCfg
    from contactmimic.tasks.tracking.mdp.motion_command import MotionCommandCfg


class MultiMotionCommand(ContactCommandBase):
    """The contact command over a set of motions, each world following one."""

    def __init__(self, cfg: MultiMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        super().__init__(cfg, env)
        m, dev = len(self.motion_names), self.device
        self.bin_failed_count = torch.zeros(m, self.max_bins, device=dev)
        self.motion_sampling = cfg.motion_sampling
        self.motion_alpha, self.motion_uniform = cfg.motion_adaptive_alpha, cfg.motion_uniform_ratio
        self.motion_failure = torch.zeros(m, device=dev)
        """Per motion: the failure rate of its ended episodes (moving average)."""
        self.motion_allowed = torch.ones(m, device=dev)
        self.motion_stats = MotionStats(self.motion_names, self.num_envs, env.step_dt, dev)
        self.focus: int | None = None
        self.focus_motion(None)

    def _reference(self, cfg: MotionCommandCfg, env: ManagerBasedRLEnv) -> MotionReference:
        """Every motion's clips packed along time (``multi_motion_pack.py``)."""
        assert isinstance(cfg, MultiMotionSettings)
        if env.scene.contacts is None:
            raise ContactMimicError("a motion set needs a scene with its objects")
        self.packed: PackedMotions = pack_motions(
            cfg.motions, load_motion_clip, env, list(cfg.body_names), cfg.anchor_body,
            cfg.bin_duration_s)
        self.motion_names = self.packed.names
        self.max_bins = self.packed.max_bins
        t = self._packed = self.packed.tensors(self.device)
        return MotionReference(
            clips=self.packed.clips, joint_pos=t["ref_joint_pos"], joint_vel=t["ref_joint_vel"],
            body_pos=t["ref_body_pos"], body_quat=t["ref_body_quat"],
            body_lin_vel=t["ref_body_lin_vel"], body_ang_vel=t["ref_body_ang_vel"],
            anchor_pos=t["ref_anchor_pos_all"], anchor_quat=t["ref_anchor_quat_all"],
            root_pos=t["ref_root_pos"], root_quat=t["ref_root_quat"],
            root_lin_vel=t["ref_root_lin_vel"], root_ang_vel=t["ref_root_ang_vel"])

    def _init_contact_clips(self, cfg: ContactMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        assert isinstance(cfg, MultiMotionSettings) and env.scene.contacts is not None
        dev, n, packed, t = self.device, self.num_envs, self.packed, self._packed
        self.ref_labels = t["ref_labels"]
        self.ref_object_pose = t["ref_object_pose"]
        self.clip_offset = t["clip_offset"]
        self.clip_length = t["clip_length"]
        self.clip_is_near = t["clip_is_near"]
        self.clip_inflation = t["clip_inflation"]
        self.near_clips = t["near_clips"]
        self.num_far = t["num_far"]
        self.motion_length = t["motion_length"]
        self.task_masks = t["task_masks"]
        self.motion_columns = t["motion_columns"]
        self.moving_entities = t["moving_entities"]
        self.static_poses = t["static_poses"]
        self.entity_active = t["entity_active"]
        self.num_bins_of = t["num_bins_of"]
        self.frames_per_bin = t["frames_per_bin"]
        self.bin_valid = t["bin_valid"]
        self.entities = tuple(env.scene.objects.values())
        self.placement = ObjectPlacement(
            self.entities, self.ref_object_pose, self.moving_entities, self.static_poses,
            self.entity_active, torch.ones(len(self.entities), dtype=torch.bool, device=dev))
        self.placement.park_apart()
        self.motion = torch.zeros(n, dtype=torch.long, device=dev)
        self.label_motion = torch.zeros(n, dtype=torch.long, device=dev)
        """Per world: the motion whose labels it is given (its own unless ``mixed``)."""
        self.columns = torch.zeros(n, packed.num_slots, dtype=torch.long, device=dev)
        self.contacts = MotionContacts(env.scene.contacts, self.columns, packed.part_names[0])
        env.scene.contacts = self.contacts
        self.columns.copy_(self.motion_columns[self.motion])
        for clip, path in zip(self.clips, packed.paths, strict=True):
            self.contacts.check_label_axes(clip.contact_body_names, (), f"clip {path}")
        self.body_names = tuple(self.clip.contact_body_names)
        m = len(self.motion_names)
        partner = list(range(m))
        for a, b in parse_mix_groups(cfg.mix_contact_groups, self.motion_names):
            partner[a], partner[b] = b, a
        self.partner = torch.tensor(partner, device=dev)
        self.has_partner = self.partner != torch.arange(m, device=dev)

    def _episode_draw(self, cfg: ContactMotionCommandCfg) -> EpisodeDraw:
        """The contact command's draw, with the label mixing of the grouped motions."""
        assert isinstance(cfg, MultiMotionSettings)
        return EpisodeDraw(self.num_envs, self.device, cfg.stand_ratio, cfg.p_remove, cfg.p_far,
                           cfg.p_flip, mix_prob=cfg.mix_contact_prob,
                           grouped_share=float(self.has_partner.float().mean()))

    @property
    def mixed(self) -> torch.Tensor:
        """(N,) bool: the world is given its motion's partner's labels."""
        return self.draw.mixed

    # ------------------------------------------------------------------ one motion
    def motion_index(self, name: str) -> int:
        if name not in self.motion_names:
            raise ContactMimicError(
                f"unknown motion {name!r}; choose from {', '.join(self.motion_names)}")
        return self.motion_names.index(name)

    def focus_motion(self, name: str | None) -> None:
        """Draw only motion ``name`` from now on (None: all of them again) and point the
        single-motion attributes at it (motion 0 when None)."""
        self.focus = None if name is None else self.motion_index(name)
        k = self.focus or 0
        self.motion_allowed.fill_(1.0 if name is None else 0.0)
        self.motion_allowed[k] = 1.0
        p = self.packed
        self.clip = self.clips[p.near_clip[k]]
        self.num_frames = p.lengths[k]
        near = p.offsets[p.near_clip[k]]
        self.orig_labels = self.ref_labels[near : near + p.lengths[k]]
        self.task_mask = self.task_masks[k]
        self.part_names = p.part_names[k]
        self.eval_far_index = p.eval_far_clip[k]
        self.far_inflations_m = p.far_inflations_m[k]
        self.object = self.entities[p.moving_entity[k]]

    @property
    def num_clips(self) -> int:
        """The clips of the focused motion (1 + its far variants)."""
        k = self.focus or 0
        return 1 + len(self.packed.far_inflations_m[k])

    def _followed_name(self) -> str:
        return f"motion {self.motion_names[self.focus or 0]}"

    # ------------------------------------------------------------------ reference
    def refresh_frame(self) -> None:
        torch.add(self.time_steps, self.clip_offset[self.clip_index], out=self._frame)

    def _last_frames(self) -> torch.Tensor | int:
        return self.clip_length[self.clip_index] - 1

    @property
    def far(self) -> torch.Tensor:
        """(N,) bool: the world follows far keypoints."""
        return ~self.clip_is_near[self.clip_index]

    @property
    def target_labels(self) -> torch.Tensor:
        """(N, B, S) the commanded labels (the label motion's, augmentations applied)."""
        def build() -> torch.Tensor:
            src = self.label_motion
            near = self.clip_offset[self.near_clips[src]] + torch.minimum(
                self.time_steps, self.motion_length[src] - 1)
            task = self.ref_labels[near]
            labels = torch.where(self.mixed[:, None, None], task, self.ref_labels[self.frame])
            return commanded_labels(labels, task, self.task_masks[src], ~self.far ^ self.flip,
                                    self.removed[:, None, None].float(), self.override)

        return shared(self, "target_labels", build)

    @property
    def world_task_mask(self) -> torch.Tensor:
        return self.task_masks[self.label_motion]

    # ------------------------------------------------------------------ steps
    def refresh_state(self) -> None:
        super().refresh_state()
        self.motion_stats.count_step(self.motion, [self.metrics["error_body_pos"],
                                                   self.metrics["error_joint_pos"]])

    # ------------------------------------------------------------------ resets
    def _draw_motions(self, n: int) -> torch.Tensor:
        m = len(self.motion_names)
        if self.motion_sampling == "adaptive":
            weights = self.motion_failure + self.motion_uniform / m
        else:
            weights = torch.ones_like(self.motion_failure)
        cdf = (weights * self.motion_allowed).cumsum(0)
        u = torch.rand(n, device=self.device) * cdf[-1]
        return torch.searchsorted(cdf, u).clamp(max=m - 1)

    def _resample(self, env_mask: torch.Tensor) -> None:
        env = self.env
        ended, failed = self._count_ends(env_mask)
        self.motion_stats.count_episodes(self.motion, ended, failed, env.episode_length_buf)
        self._count_failures(env_mask & env.termination_manager.terminated, ended)
        motion = torch.where(env_mask, self._draw_motions(self.num_envs), self.motion)
        self.motion.copy_(motion)
        far, variant = self.draw.draw(env_mask, self.num_far[motion], self.has_partner[motion])
        near = self.near_clips[motion]
        torch.where(env_mask, torch.where(far, near + 1 + variant, near), self.clip_index,
                    out=self.clip_index)
        label_motion = torch.where(self.mixed, self.partner[motion], motion)
        torch.where(env_mask, label_motion, self.label_motion, out=self.label_motion)
        torch.where(env_mask[:, None], self.motion_columns[motion], self.columns,
                    out=self.columns)
        self._sample_start_frames(env_mask)
        self._write_reference_state(env_mask)
        self._place_and_count(env_mask)
        self.motion_stats.count_starts(self.motion, env_mask)

    def _count_failures(self, failed: torch.Tensor, ended: torch.Tensor) -> None:
        """Failures per bin of each motion (the bins) and per motion (its weight)."""
        motion = self.motion
        fpb = self.frames_per_bin[motion]
        nb = self.num_bins_of[motion]
        fail_bins = torch.minimum((self.time_steps.float() / fpb).long(), nb - 1)
        flat = motion * self.max_bins + fail_bins
        current = torch.zeros(self.bin_failed_count.numel(), device=self.device).scatter_add_(
            0, flat, failed.float()).view_as(self.bin_failed_count)
        alpha = self.adaptive_alpha
        self.bin_failed_count.mul_(1.0 - alpha).add_(alpha * current)
        hot = self.motion_stats.one_hot(motion)
        ends, fails = hot.T @ ended.float(), hot.T @ (failed & ended).float()
        rate = fails / ends.clamp(min=1.0)
        a = self.motion_alpha
        self.motion_failure.copy_(torch.where(ends > 0, (1 - a) * self.motion_failure + a * rate,
                                              self.motion_failure))

    def _bin_probabilities(self) -> torch.Tensor:
        """(M, max_bins) each motion's start-bin probabilities (0 past its bins)."""
        p = (self.bin_failed_count + self.adaptive_uniform_ratio
             / self.num_bins_of.float()[:, None]) * self.bin_valid
        if self.kernel.numel() > 1:
            rows = []
            for k, nb in enumerate(self.packed.num_bins):
                padded = torch.nn.functional.pad(
                    p[k, :nb][None, None], (0, self.kernel.numel() - 1), mode="replicate")
                row = torch.nn.functional.conv1d(padded, self.kernel[None, None]).view(-1)
                rows.append(torch.nn.functional.pad(row, (0, self.max_bins - nb)))
            p = torch.stack(rows)
        return p / p.sum(dim=1, keepdim=True)

    def _sample_start_frames(self, env_mask: torch.Tensor) -> None:
        n, dev = self.num_envs, self.device
        probs = self._bin_probabilities()
        cdf = probs.cumsum(1)[self.motion]  # (N, max_bins)
        u = torch.rand(n, 1, device=dev) * cdf[:, -1:]
        nb = self.num_bins_of[self.motion]
        bins = torch.minimum(torch.searchsorted(cdf, u).squeeze(1), nb - 1)
        frame = ((bins.float() + torch.rand(n, device=dev)) * self.frames_per_bin[self.motion])
        last = self.clip_length[self.clip_index] - 2
        frame = self._start_frames(torch.minimum(frame.long(), last))
        torch.where(env_mask, frame, self.time_steps, out=self.time_steps)
        self.refresh_frame()
        entropy = -(probs * (probs + 1e-12).log()).sum(1) / torch.log(
            self.num_bins_of.float().clamp(min=2.0))
        self.metrics["sampling_entropy"].copy_(entropy[self.motion])
        k = self.focus or 0
        self.metrics["sampling_top1_bin"].copy_(
            (probs[k].argmax().float() / self.packed.num_bins[k]).expand(n))

    def window_logs(self) -> dict[str, torch.Tensor]:
        return {**super().window_logs(), **self.motion_stats.window_logs()}

    # ------------------------------------------------------------------ tools
    def _follow(self, env_mask: torch.Tensor, far: bool) -> None:
        """The focused motion (motion 0 when none is focused), its own labels."""
        k = self.focus or 0
        m = env_mask
        self.motion.masked_fill_(m, k)
        self.label_motion.masked_fill_(m, k)
        self.mixed.masked_fill_(m, False)
        self.clip_index.masked_fill_(m, self.eval_far_index if far else self.packed.near_clip[k])
        self.columns.copy_(torch.where(m[:, None], self.motion_columns[self.motion],
                                       self.columns))

    def sampling_state(self) -> dict[str, torch.Tensor]:
        """The failure counts per bin of each motion, and the failure rate per motion that
        weighs the motion draw (``motion_sampling="adaptive"``)."""
        return {**super().sampling_state(), "motion_failure": self.motion_failure}


@dataclass(kw_only=True)
class MultiMotionCommandCfg(MultiMotionSettings):
    """``MultiMotionCommand``: a set of motions in one policy (``multi_motion_cfg.py``)."""

    class_type: type[CommandTerm] = MultiMotionCommand
