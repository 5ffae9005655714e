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
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.errors import ClipFormatError, ContactMimicError
from contactmimic.managers.command_manager import CommandTerm
from contactmimic.motion.far_variants import EVAL_INFLATION_M
from contactmimic.sim.start_clearance import StartClearanceCfg
from contactmimic.tasks.contact.mdp.episode_kind_stats import EpisodeKindStats
from contactmimic.tasks.contact.mdp.start_clearance import start_clearance_of
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand, MotionCommandCfg

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

VARIANTS = ("near_on", "near_off", "far_off", "far_on", "removed", "stand")
"""The kinds of episode a reset draws: near or far keypoints with the task label on or off,
the object removed, or standing still at frame 0 (the stand-still curriculum)."""


class ContactMotionCommand(MotionCommand):
    episode_kind_names: tuple[str, ...] = VARIANTS
    """The kinds of episode, in ``episodes_started`` order."""

    def __init__(self, cfg: ContactMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        """``cfg.far_clip_path``: one far clip or several (its variants, e.g. one per
        inflation); each episode with far keypoints follows one of them."""
        far_clip_path, clip_path = cfg.far_clip_path, cfg.clip_path
        if far_clip_path is None:
            extra: tuple[str, ...] = ()
        elif isinstance(far_clip_path, str):
            extra = (far_clip_path,)
        else:
            extra = tuple(far_clip_path)
        super().__init__(dataclasses.replace(cfg, extra_clip_paths=extra), env)
        clip = self.clip
        contacts = env.scene.contacts
        if clip.contact_labels is None or contacts is None:
            raise ClipFormatError(
                f"clip {clip_path} has no contact labels or the task no object "
                "(SceneCfg.objects); contact tasks need a clip from tools/make_clips.py"
            )
        self.contacts = contacts
        """The robot's contacts with the scene's objects (``sim/entities.py``): the label
        axes, |F|(b, p), d(b, p)."""
        name = clip.object_name if clip.object_name in env.scene else next(iter(env.scene))
        self.object = env.scene[name]
        """The entity the clip moves (``object_name``; the others stand where the scene
        puts them): pose, parking."""
        self.others = tuple(o for o in env.scene.objects.values() if o is not self.object)
        removable = cfg.remove_objects
        if removable is None:
            removable = tuple(env.scene)
        for r in removable:
            env.scene[r]
        self.removable = tuple(removable)
        """The objects the removal augmentation parks (their labels then read 0)."""
        self.removal_columns = contacts.part_mask(self.removable).float()
        dev = self.device
        for c, path in zip(self.clips, (clip_path, *extra), strict=True):
            contacts.check_label_axes(c.contact_body_names, c.object_part_names, f"clip {path}")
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
        self.p_far = cfg.p_far if extra else 0.0
        self.far_inflations_m = tuple(float(c.metadata.get("inflation_m", 0.0))
                                      for c in self.clips[1:])
        """Inflation (m) of each far variant, clip_index 1..K."""
        self.eval_far_index = self._eval_far_index()
        """The clip index of the far variant that evaluation and the viewer follow."""
        self._init_episode_state(cfg)
        poses = clip.object_pose
        if poses is None:
            poses = np.tile(self.object.default_pose.cpu().numpy(), (clip.num_frames, 1))
        # Each clip's own object track, stacked like the other reference arrays, so a world's
        # object starts where the trajectory it follows has it. A far clip routes the robot
        # around the object, so its track is the object at rest where the motion starts
        # (tools/make_clips.py stores it; a far clip without one gets that rest pose).
        rest = np.tile(poses[:1], (clip.num_frames, 1))
        stacked = np.concatenate([poses] + [rest if c.object_pose is None else c.object_pose
                                            for c in self.clips[1:]])
        self.ref_object_pose = torch.as_tensor(stacked, dtype=torch.float32, device=dev)
        """(C * T, 7) object pose (position, quaternion w, x, y, z) per clip and frame."""
        self.clip_inflation = torch.tensor([0.0, *self.far_inflations_m], device=dev)
        """(C,) inflation (m) of each clip's geometry, 0 for the near clip."""
        self._init_episode_kinds(env)
        self.start_clearance = start_clearance_of(cfg.start_clearance, env, self.metrics)
        """Moves reset robots out of the objects (``sim/start_clearance.py``); None: off."""

    def _init_episode_state(self, cfg: ContactMotionCommandCfg) -> None:
        """The augmentations' per-world state (all off) and their probabilities, once
        ``body_names`` is known."""
        n, dev = self.num_envs, self.device
        self.p_remove, self.p_flip = cfg.p_remove, cfg.p_flip
        self.removed = torch.zeros(n, dtype=torch.bool, device=dev)
        self._never = torch.zeros(n, dtype=torch.bool, device=dev)
        self.flip = torch.zeros(n, dtype=torch.bool, device=dev)
        self.stand = torch.zeros(n, dtype=torch.bool, device=dev)
        """Per world: a stand episode (reference held at frame 0, object in place)."""
        self.stand_ratio = cfg.stand_ratio
        self.stand_steps_left = torch.zeros(n, dtype=torch.long, device=dev)
        """Per world: control steps left in its stand episode (the clip's frames left from
        the start frame drawn as for a motion episode); a stand episode ends at 0."""
        self._steps_to_end = torch.zeros(n, dtype=torch.long, device=dev)
        """The last reset draw's clip frames left from each world's drawn start frame."""
        self.override = torch.full((n, len(self.body_names)), -1.0, device=dev)
        """Test-time per-body command override: -1 follow the clip, 0 off, 1 on."""

    def _init_episode_kinds(self, env: ManagerBasedRLEnv) -> None:
        """The per-episode kind metrics, the counts of episodes started per kind
        (``episode_kind_names`` order) and the per-kind statistics of the log window, once
        the probabilities are set (``configured_mix``)."""
        n, dev, kinds = self.num_envs, self.device, self.episode_kind_names
        for v in kinds:
            self.metrics[f"variant_{v}"] = torch.zeros(n, device=dev)
        self.metrics["far_inflation_m"] = torch.zeros(n, device=dev)
        """Inflation of the followed far variant per world (0 near), logged per episode."""
        self.episodes_started = torch.zeros(len(kinds), device=dev)
        """Episodes started per kind since the env was built."""
        self._started_in_window = torch.zeros(len(kinds), device=dev)
        self._window_mix = torch.zeros(len(kinds), device=dev)
        self.kind_stats = EpisodeKindStats(
            kinds=tuple(k for k, share in self.configured_mix().items() if share > 0),
            num_envs=n, step_dt=env.step_dt, device=dev)
        """The per-kind contact and failure statistics of the log window (``Kind/...``)."""

    def _eval_far_index(self) -> int:
        if not self.far_inflations_m:
            return 0
        for k, d in enumerate(self.far_inflations_m):
            if abs(d - EVAL_INFLATION_M) < 1e-6:
                return k + 1
        return len(self.far_inflations_m) // 2 + 1

    # ------------------------------------------------------------------ labels
    @property
    def target_labels(self) -> torch.Tensor:
        """(N, B, P) the commanded c̄ this step, augmentations applied."""
        labels = self.ref_labels[self.frame]
        on = (self.clip_index == 0) ^ self.flip  # task labels on: near xor flip
        task = self.orig_labels[self.time_steps] * self.task_mask * on[:, None, None].float()
        out = labels * (1.0 - self.task_mask) + task
        out = out * (1.0 - self.removed[:, None, None].float() * self.removal_columns)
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
        parked = self.removed if self.object.name in self.removable else self._never
        self.object.write_pose_or_park(env_mask, self.ref_object_pose[self.frame], parked)
        for other in self.others:
            parked = self.removed if other.name in self.removable else self._never
            other.write_pose_or_park(env_mask, other.default_pose.expand(self.num_envs, 7),
                                     parked)

    # ------------------------------------------------------------------ steps
    def refresh_state(self) -> None:
        """After the physics: the motion command's update, then this step's task-pair
        contacts against the labels the policy was given, counted per kind of episode."""
        super().refresh_state()
        self.kind_stats.count_step(self._episode_kinds(), self.target_labels,
                                   self.contacts.in_contact(), self.task_mask)

    def _update(self) -> None:
        """Advance the reference by one frame; stand episodes stay at frame 0."""
        advanced = torch.clamp(self.time_steps + 1, max=self.num_frames - 1)
        self.time_steps.copy_(torch.where(self.stand, 0, advanced))
        self._count_stand_step()
        self.refresh_frame()

    def _count_stand_step(self) -> None:
        """One control step of every stand episode gone."""
        self.stand_steps_left.sub_(self.stand.long()).clamp_(min=0)

    @property
    def at_end(self) -> torch.Tensor:
        """The clip's last frame, or a stand episode's drawn length, reached."""
        return super().at_end | self.stand_over

    @property
    def stand_over(self) -> torch.Tensor:
        """(N,) bool: a stand episode that has lasted its drawn length."""
        return self.stand & (self.stand_steps_left <= 0)

    def _last_frames(self) -> torch.Tensor | int:
        """The last frame of the clip each world follows."""
        return self.num_frames - 1

    def _start_frames(self, frames: torch.Tensor) -> torch.Tensor:
        """Stand episodes start at frame 0; the clip's frames left from the drawn start are
        kept for their length."""
        self._steps_to_end.copy_(self._last_frames() - frames)
        return torch.where(self.stand, 0, frames)

    # ------------------------------------------------------------------ resets
    def _episode_kinds(self) -> dict[str, torch.Tensor]:
        """(N,) bool per kind of episode (``VARIANTS``), each world in exactly one."""
        near, kept = self.clip_index == 0, ~self.removed & ~self.stand
        return {
            "near_on": kept & near & ~self.flip,
            "near_off": kept & near & self.flip,
            "far_off": kept & ~near & ~self.flip,
            "far_on": kept & ~near & self.flip,
            "removed": self.removed,
            "stand": self.stand,
        }

    def _resample(self, env_mask: torch.Tensor) -> None:
        n, dev = self.num_envs, self.device
        kinds = self._episode_kinds()
        ended = env_mask & (self.env.episode_length_buf > 0)  # not a build or a tool's reset
        self.kind_stats.count_episodes(
            kinds, ended, ended & self.env.termination_manager.terminated,
            self.env.episode_length_buf)
        stand = torch.rand(n, device=dev) < self.stand_ratio
        removed = (torch.rand(n, device=dev) < self.p_remove) & ~stand
        far = (torch.rand(n, device=dev) < self.p_far) & ~removed & ~stand
        flip = (torch.rand(n, device=dev) < self.p_flip) & ~removed & ~stand
        self.stand.copy_(torch.where(env_mask, stand, self.stand))
        # the far variant, uniform over 1..K (K = 0 never draws far: p_far is 0 then)
        nfar = max(self.num_clips - 1, 1)
        variant = (torch.rand(n, device=dev) * nfar).long().clamp(max=nfar - 1) + 1
        self.removed.copy_(torch.where(env_mask, removed, self.removed))
        self.flip.copy_(torch.where(env_mask, flip, self.flip))
        clip_index = torch.where(far, variant, 0)
        self.clip_index.copy_(torch.where(env_mask, clip_index, self.clip_index))
        super()._resample(env_mask)
        self._place_and_count(env_mask)

    def _place_and_count(self, env_mask: torch.Tensor) -> None:
        """Once the reference state of the worlds in ``env_mask`` is written: their objects
        placed (or parked), the robots moved out of them, and their episode kinds recorded
        in the per-episode metrics and the counts of episodes started."""
        self._write_object(env_mask)
        self.stand_steps_left.copy_(torch.where(env_mask & self.stand, self._steps_to_end,
                                                self.stand_steps_left))
        if self.start_clearance is not None:
            self.start_clearance.apply(env_mask, self.write_reference_state_without_noise)
        for k, v in self._episode_kinds().items():
            self.metrics[f"variant_{k}"].copy_(v.float())
        self.metrics["far_inflation_m"].copy_(self.clip_inflation[self.clip_index])
        started = torch.stack(
            [self.metrics[f"variant_{v}"] for v in self.episode_kind_names]) @ env_mask.float()
        self._started_in_window.add_(started)
        self.episodes_started.add_(started)

    def window_logs(self) -> dict[str, torch.Tensor]:
        """``Mix/<kind>``: the share of each kind of episode among those started in the
        window (a rollout), what the policy was taught; a window without a start repeats
        the last shares."""
        total = self._started_in_window.sum()
        mix = self._started_in_window / total.clamp(min=1.0)
        self._window_mix.copy_(torch.where(total > 0, mix, self._window_mix))
        self._started_in_window.zero_()
        logs = {f"Mix/{v}": self._window_mix[i] for i, v in enumerate(VARIANTS)}
        logs.update(self.kind_stats.window_logs())
        return logs

    def configured_mix(self) -> dict[str, float]:
        """The share of each kind of episode the probabilities give: stand stand_ratio; of
        the rest, removed p_remove; of what is left, far p_far and flip p_flip
        independently."""
        stand = self.stand_ratio
        moving = 1.0 - stand
        kept, far, flip = moving * (1.0 - self.p_remove), self.p_far, self.p_flip
        return {"near_on": kept * (1 - far) * (1 - flip), "near_off": kept * (1 - far) * flip,
                "far_off": kept * far * (1 - flip), "far_on": kept * far * flip,
                "removed": moving * self.p_remove, "stand": stand}

    def start_episode(self, env_mask: torch.Tensor, frame: int = 0, far: bool = False,
                      flip: bool = False, removed: bool = False) -> None:
        """Put the worlds in ``env_mask`` at ``frame`` of one trajectory set (evaluation:
        near/far keypoints x label on/off, or the object removed), exactly on the reference
        (no reset noise). Far keypoints are those of ``eval_far_index``. The caller then
        refreshes kinematics (``eval.rollout`` does)."""
        if far and self.num_clips < 2:
            raise ContactMimicError("this task has no far (inflated-geometry) clip")
        m = env_mask
        index = self.eval_far_index if far else 0
        self.clip_index.copy_(torch.where(m, index, self.clip_index))
        self.flip.copy_(torch.where(m, flip, self.flip))
        self.removed.copy_(torch.where(m, removed, self.removed))
        self.stand.masked_fill_(m, False)
        self.start_at(m, frame)
        self._write_object(m)

    def switch_trajectory(self, env_mask: torch.Tensor, far: bool, removed: bool) -> None:
        """Mid-episode (the viewer): follow the near or far (``eval_far_index``) keypoints
        from the same time step, and park or restore the object, without moving the robot.
        A restored object goes where the followed trajectory has it now. The caller then
        refreshes kinematics (``env.refresh_after_state_write``)."""
        if far and self.num_clips < 2:
            raise ContactMimicError("this task has no far (inflated-geometry) clip")
        m = env_mask
        index = self.eval_far_index if far else 0
        self.clip_index.copy_(torch.where(m, index, self.clip_index))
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

    def run_record(self, earlier: Mapping[str, Any]) -> dict[str, Any]:
        """``training_mix``: the share of each kind of episode its probabilities give and
        the share actually started, over every piece of the run (``earlier``: the resumed
        run's record)."""
        counts = dict(zip(self.episode_kind_names, self.episodes_started.cpu().tolist(),
                          strict=True))
        for k, v in ((earlier.get("training_mix") or {}).get("episodes_started") or {}).items():
            counts[k] = counts.get(k, 0.0) + float(v)
        total = sum(counts.values())
        return {"training_mix": {
            "configured": {k: round(v, 4) for k, v in self.configured_mix().items()},
            "started": {k: round(v / max(total, 1.0), 4) for k, v in counts.items()},
            "episodes_started": {k: int(v) for k, v in counts.items()}}}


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
    def of(motion: MotionCommandCfg, **contact: Any) -> ContactMotionCommandCfg:
        """The contact command of a motion command's settings (a tracking recipe)."""
        fields = {f.name: getattr(motion, f.name) for f in dataclasses.fields(MotionCommandCfg)
                  if f.name != "class_type"}
        return ContactMotionCommandCfg(**fields, **contact)
