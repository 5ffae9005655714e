"""The contact command over a set of motions (one policy, several motions).

The clips of all motions (each motion's near clip, then its far variants) are packed along
time, without padding: clip c occupies rows ``clip_offset[c]`` to ``clip_offset[c] +
clip_length[c] - 1`` of every reference array, and a world's ``frame`` is its clip's offset
plus its time step. At reset each world draws its motion (uniform or failure-weighted),
then the episode kind exactly as ``ContactMotionCommand`` does (stand, removed, far, flip),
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

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_manager import CommandTerm
from contactmimic.tasks.contact.mdp.contact_command import VARIANTS, ContactMotionCommand
from contactmimic.tasks.contact.mdp.motion_contacts import MotionContacts
from contactmimic.tasks.contact.mdp.motion_stats import MotionStats
from contactmimic.tasks.contact.mdp.multi_motion_cfg import MultiMotionSettings, parse_mix_groups
from contactmimic.tasks.contact.mdp.multi_motion_pack import PackedMotions, pack_motions
from contactmimic.tasks.contact.mdp.start_clearance import start_clearance_of
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand
from contactmimic.tasks.tracking.mdp.motion_reference import load_motion_clip

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

MULTI_VARIANTS = (*VARIANTS, "mixed")
"""The kinds of episode of a motion set: those of one motion, and swapped labels."""


class MultiMotionCommand(ContactMotionCommand):
    def __init__(self, cfg: MultiMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        first = cfg.motions[0]
        MotionCommand.__init__(
            self, dataclasses.replace(cfg, clip_path=first.clip_path, extra_clip_paths=()), env)
        if env.scene.contacts is None:
            raise ContactMimicError("a motion set needs a scene with its objects")
        dev, n = self.device, self.num_envs
        packed = pack_motions(cfg.motions, load_motion_clip, env, list(cfg.body_names),
                              cfg.anchor_body, cfg.bin_duration_s)
        self.packed: PackedMotions = packed
        self.max_bins = packed.max_bins
        self.motion_names = packed.names
        self.clips = packed.clips
        t = packed.tensors(dev)
        self.ref_joint_pos = t["ref_joint_pos"]
        self.ref_joint_vel = t["ref_joint_vel"]
        self.ref_body_pos = t["ref_body_pos"]
        self.ref_body_quat = t["ref_body_quat"]
        self.ref_body_lin_vel = t["ref_body_lin_vel"]
        self.ref_body_ang_vel = t["ref_body_ang_vel"]
        self.ref_anchor_pos_all = t["ref_anchor_pos_all"]
        self.ref_anchor_quat_all = t["ref_anchor_quat_all"]
        self.ref_root_pos = t["ref_root_pos"]
        self.ref_root_quat = t["ref_root_quat"]
        self.ref_root_lin_vel = t["ref_root_lin_vel"]
        self.ref_root_ang_vel = t["ref_root_ang_vel"]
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
        m = len(self.motion_names)
        self.entities = tuple(env.scene.objects.values())
        for e, view in enumerate(self.entities):  # parked free objects apart from each other
            if not view.fixed:
                view.park_pose = view.park_pose + torch.tensor(
                    [0.0, 5.0 * e, 0.0, 0.0, 0.0, 0.0, 0.0], device=dev)
        self.motion = torch.zeros(n, dtype=torch.long, device=dev)
        """Per world: the motion it follows."""
        self.label_motion = torch.zeros(n, dtype=torch.long, device=dev)
        """Per world: the motion whose labels it is given (its own unless ``mixed``)."""
        self.mixed = torch.zeros(n, dtype=torch.bool, device=dev)
        self.columns = torch.zeros(n, packed.num_slots, dtype=torch.long, device=dev)
        self.contacts = MotionContacts(env.scene.contacts, self.columns, packed.part_names[0])
        env.scene.contacts = self.contacts
        self.columns.copy_(self.motion_columns[self.motion])
        for clip, path in zip(self.clips, packed.paths, strict=True):
            self.contacts.check_label_axes(clip.contact_body_names, (), f"clip {path}")
        self.body_names = tuple(self.clip.contact_body_names)
        partner = list(range(m))
        for a, b in parse_mix_groups(cfg.mix_contact_groups, self.motion_names):
            partner[a], partner[b] = b, a
        self.partner = torch.tensor(partner, device=dev)
        self.has_partner = self.partner != torch.arange(m, device=dev)
        self.mix_prob = cfg.mix_contact_prob
        self._init_episode_state(cfg)
        self.p_far = cfg.p_far
        self.motion_sampling = cfg.motion_sampling
        self.motion_alpha, self.motion_uniform = cfg.motion_adaptive_alpha, cfg.motion_uniform_ratio
        self.motion_failure = torch.zeros(m, device=dev)
        """Per motion: the failure rate of its ended episodes (moving average)."""
        self.motion_allowed = torch.ones(m, device=dev)
        self.bin_failed_count = torch.zeros(m, self.max_bins, device=dev)
        self.episode_kind_names = MULTI_VARIANTS
        """The kinds of episode, in ``episodes_started`` order."""
        self._init_episode_kinds(env)
        self.motion_stats = MotionStats(self.motion_names, n, env.step_dt, dev)
        self.start_clearance = start_clearance_of(cfg.start_clearance, env, self.metrics)
        self.focus: int | None = None
        self.focus_motion(None)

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
        self.others = tuple(e for e in self.entities if e is not self.object)
        self.removable = tuple(e.name for e in self.entities)

    @property
    def num_clips(self) -> int:
        """The clips of the focused motion (1 + its far variants)."""
        k = self.focus or 0
        return 1 + len(self.packed.far_inflations_m[k])

    # ------------------------------------------------------------------ reference
    def refresh_frame(self) -> None:
        torch.add(self.time_steps, self.clip_offset[self.clip_index], out=self._frame)

    @property
    def at_end(self) -> torch.Tensor:
        return (self.time_steps >= self.clip_length[self.clip_index] - 1) | self.stand_over

    def _last_frames(self) -> torch.Tensor | int:
        return self.clip_length[self.clip_index] - 1

    def _update(self) -> None:
        last = self.clip_length[self.clip_index] - 1
        advanced = torch.minimum(self.time_steps + 1, last)
        self.time_steps.copy_(torch.where(self.stand, 0, advanced))
        self._count_stand_step()
        self.refresh_frame()

    @property
    def far(self) -> torch.Tensor:
        """(N,) bool: the world follows far keypoints."""
        return ~self.clip_is_near[self.clip_index]

    @property
    def target_labels(self) -> torch.Tensor:
        """(N, B, S) the commanded labels (the label motion's, augmentations applied)."""
        src = self.label_motion
        near = self.clip_offset[self.near_clips[src]] + torch.minimum(
            self.time_steps, self.motion_length[src] - 1)
        labels = torch.where(self.mixed[:, None, None], self.ref_labels[near],
                             self.ref_labels[self.frame])
        mask = self.task_masks[src]
        on = ~self.far ^ self.flip
        out = labels * (1.0 - mask) + self.ref_labels[near] * mask * on[:, None, None].float()
        out = out * (1.0 - self.removed[:, None, None].float())
        keep = self.override < 0
        forced = self.override.clamp(min=0.0)[:, :, None] * mask
        return torch.where(keep[:, :, None], out, forced)

    @property
    def object_pose_w(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Per world: the pose of the object its motion moves."""
        index = self.moving_entities[self.motion]
        pos = torch.stack([e.pos_w for e in self.entities], 1)
        quat = torch.stack([e.quat_w for e in self.entities], 1)
        rows = torch.arange(self.num_envs, device=self.device)
        return pos[rows, index], quat[rows, index]

    def _write_object(self, env_mask: torch.Tensor) -> None:
        """Each entity of the worlds in ``env_mask``: at its pose in the world's motion (the
        moving one on the followed track), parked where the motion does not use it or the
        episode removes the objects."""
        motion = self.motion
        track = self.ref_object_pose[self.frame]
        for e, view in enumerate(self.entities):
            moving = (self.moving_entities[motion] == e)[:, None]
            pose = torch.where(moving, track, self.static_poses[motion, e])
            parked = ~self.entity_active[motion, e] | self.removed
            view.write_pose_or_park(env_mask, pose, parked)

    # ------------------------------------------------------------------ steps
    def refresh_state(self) -> None:
        MotionCommand.refresh_state(self)
        self.kind_stats.count_step(self._episode_kinds(), self.target_labels,
                                   self.contacts.in_contact(), self.task_masks[self.label_motion])
        self.motion_stats.count_step(self.motion, [self.metrics["error_body_pos"],
                                                   self.metrics["error_joint_pos"]])

    def _episode_kinds(self) -> dict[str, torch.Tensor]:
        near, kept = ~self.far, ~self.removed & ~self.stand & ~self.mixed
        return {"near_on": kept & near & ~self.flip, "near_off": kept & near & self.flip,
                "far_off": kept & ~near & ~self.flip, "far_on": kept & ~near & self.flip,
                "removed": self.removed, "stand": self.stand, "mixed": self.mixed}

    def configured_mix(self) -> dict[str, float]:
        mix = super().configured_mix()
        grouped = float(self.has_partner.float().mean())
        share = self.mix_prob * grouped * (1.0 - self.stand_ratio) * (1.0 - self.p_remove)
        kept = 1.0 - share / max(mix["near_on"] + mix["near_off"] + mix["far_off"]
                                 + mix["far_on"], 1e-9)
        for k in ("near_on", "near_off", "far_off", "far_on"):
            mix[k] *= kept
        mix["mixed"] = share
        return mix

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
        n, dev, env = self.num_envs, self.device, self.env
        ended = env_mask & (env.episode_length_buf > 0)
        failed = ended & env.termination_manager.terminated
        self.kind_stats.count_episodes(self._episode_kinds(), ended, failed,
                                       env.episode_length_buf)
        self.motion_stats.count_episodes(self.motion, ended, failed, env.episode_length_buf)
        self._count_failures(env_mask & env.termination_manager.terminated, ended)
        motion = torch.where(env_mask, self._draw_motions(n), self.motion)
        self.motion.copy_(motion)
        stand = torch.rand(n, device=dev) < self.stand_ratio
        removed = (torch.rand(n, device=dev) < self.p_remove) & ~stand
        mixed = ((torch.rand(n, device=dev) < self.mix_prob) & self.has_partner[motion]
                 & ~removed & ~stand)
        nfar = self.num_far[motion]
        far = ((torch.rand(n, device=dev) < self.p_far) & (nfar > 0) & ~removed & ~stand
               & ~mixed)
        flip = (torch.rand(n, device=dev) < self.p_flip) & ~removed & ~stand & ~mixed
        variant = (torch.rand(n, device=dev) * nfar).long().clamp(max=(nfar - 1).clamp(min=0))
        near = self.near_clips[motion]
        for dst, src in ((self.stand, stand), (self.removed, removed), (self.mixed, mixed),
                         (self.flip, flip)):
            dst.copy_(torch.where(env_mask, src, dst))
        self.clip_index.copy_(torch.where(env_mask, torch.where(far, near + 1 + variant, near),
                                          self.clip_index))
        label_motion = torch.where(mixed, self.partner[motion], motion)
        self.label_motion.copy_(torch.where(env_mask, label_motion, self.label_motion))
        self.columns.copy_(torch.where(env_mask[:, None], self.motion_columns[motion],
                                       self.columns))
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
        self.time_steps.copy_(torch.where(env_mask, frame, self.time_steps))
        self.refresh_frame()
        entropy = -(probs * (probs + 1e-12).log()).sum(1) / torch.log(
            self.num_bins_of.float().clamp(min=2.0))
        self.metrics["sampling_entropy"].copy_(entropy[self.motion])
        k = self.focus or 0
        self.metrics["sampling_top1_bin"].copy_(
            (probs[k].argmax().float() / self.packed.num_bins[k]).expand(n))

    def window_logs(self) -> dict[str, torch.Tensor]:
        total = self._started_in_window.sum()
        mix = self._started_in_window / total.clamp(min=1.0)
        self._window_mix.copy_(torch.where(total > 0, mix, self._window_mix))
        self._started_in_window.zero_()
        logs = {f"Mix/{v}": self._window_mix[i] for i, v in enumerate(MULTI_VARIANTS)}
        logs.update(self.kind_stats.window_logs())
        logs.update(self.motion_stats.window_logs())
        return logs

    # ------------------------------------------------------------------ tools
    def _set_motion(self, m: torch.Tensor, clip_index: int) -> None:
        k = self.focus or 0
        self.motion.masked_fill_(m, k)
        self.label_motion.masked_fill_(m, k)
        self.mixed.masked_fill_(m, False)
        self.clip_index.masked_fill_(m, clip_index)
        self.columns.copy_(torch.where(m[:, None], self.motion_columns[self.motion],
                                       self.columns))

    def start_episode(self, env_mask: torch.Tensor, frame: int = 0, far: bool = False,
                      flip: bool = False, removed: bool = False) -> None:
        """``ContactMotionCommand.start_episode`` on the focused motion (motion 0 when none
        is focused)."""
        if far and self.num_clips < 2:
            raise ContactMimicError(f"motion {self.motion_names[self.focus or 0]} has no far "
                                    "(inflated-geometry) clip")
        m = env_mask
        k = self.focus or 0
        self._set_motion(m, self.eval_far_index if far else self.packed.near_clip[k])
        self.flip.masked_fill_(m, flip)
        self.removed.masked_fill_(m, removed)
        self.stand.masked_fill_(m, False)
        self.start_at(m, frame)
        self._write_object(m)

    def switch_trajectory(self, env_mask: torch.Tensor, far: bool, removed: bool) -> None:
        if far and self.num_clips < 2:
            raise ContactMimicError("this motion has no far (inflated-geometry) clip")
        m = env_mask
        k = self.focus or 0
        self._set_motion(m, self.eval_far_index if far else self.packed.near_clip[k])
        self.refresh_frame()
        moved = m & (self.removed != removed)
        self.removed.masked_fill_(m, removed)
        self._write_object(moved)

    def sampling_state(self) -> dict[str, torch.Tensor]:
        """The failure counts per bin of each motion, and the failure rate per motion that
        weighs the motion draw (``motion_sampling="adaptive"``)."""
        return {**super().sampling_state(), "motion_failure": self.motion_failure}


@dataclass(kw_only=True)
class MultiMotionCommandCfg(MultiMotionSettings):
    """``MultiMotionCommand``: a set of motions in one policy (``multi_motion_cfg.py``)."""

    class_type: type[CommandTerm] = MultiMotionCommand

