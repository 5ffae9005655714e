"""What the contact commands share: the one of a clip (``contact_command.py``) and the one
of a set of motions (``multi_motion_command.py``) are siblings over this base.

Both give the policy contact labels (``contact_labels.py``), draw a kind of episode per
world at reset (``episode_draw.py``), place the scene's objects at each start
(``object_placement.py``), move the robots that start inside an object out of it
(``start_clearance.py``) and count what they started (``episode_mix.py``) and how the
labels were followed (``episode_kind_stats.py``). A subclass loads its clips (the motion
command's ``_reference``), and sets up their labels and objects in
``_init_contact_clips``; the rest is built here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.step_cache import shared
from contactmimic.tasks.contact.mdp.contact_labels import override_indices
from contactmimic.tasks.contact.mdp.episode_draw import EpisodeDraw
from contactmimic.tasks.contact.mdp.episode_kind_stats import EpisodeKindStats
from contactmimic.tasks.contact.mdp.episode_mix import EpisodeMix
from contactmimic.tasks.contact.mdp.object_placement import ObjectPlacement
from contactmimic.tasks.contact.mdp.start_clearance import start_clearance_of
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.motion.clip import MotionClip
    from contactmimic.sim.entities import SceneContacts
    from contactmimic.sim.object_view import ObjectView
    from contactmimic.sim.start_clearance import StartClearance
    from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommandCfg


def in_contact(env: ManagerBasedRLEnv, contacts: SceneContacts,
               threshold: float = 1.0) -> torch.Tensor:
    """(N, B, P) bool: ``contacts.in_contact(threshold)`` once per window of the step (the
    commands' statistics and the contact terms read it)."""
    return shared(env, ("in_contact", id(contacts), threshold),
                  lambda: contacts.in_contact(threshold))


class ContactCommandBase(MotionCommand):
    """A motion command with contact labels, objects and per-episode augmentations."""

    # set by ``_init_contact_clips``
    contacts: SceneContacts
    """The robot's contacts with the scene's objects (``sim/entities.py``): the label
    axes, |F|(b, p), d(b, p)."""
    object: ObjectView
    """The entity the (focused) clip moves: pose, parking."""
    placement: ObjectPlacement
    body_names: tuple[str, ...]
    part_names: tuple[str, ...]
    task_mask: torch.Tensor
    """(B, P) 1 on the task pairs of the (focused) clip."""
    ref_labels: torch.Tensor
    """(rows, B, P) the labels of every clip, stacked like the other reference arrays."""
    orig_labels: torch.Tensor
    """(T, B, P) the (focused) main clip's labels."""
    ref_object_pose: torch.Tensor
    """(rows, 7) the moved object's pose (position, quaternion w, x, y, z) per row."""
    clip_inflation: torch.Tensor
    """(clips,) inflation (m) of each clip's geometry, 0 for a near clip."""
    far_inflations_m: tuple[float, ...]
    """Inflation (m) of each far variant of the (focused) clip."""
    eval_far_index: int
    """The clip index of the far variant that evaluation and the viewer follow."""
    motion: torch.Tensor
    """Per world: the motion it follows (one clip: 0)."""
    clip: MotionClip

    def __init__(self, cfg: ContactMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        super().__init__(cfg, env)
        self._init_contact_clips(cfg, env)
        n, dev = self.num_envs, self.device
        self.draw = self._episode_draw(cfg)
        """The kinds of episode drawn at reset and each world's current kind."""
        self.episode_kind_names = self.draw.kind_names
        """The kinds of episode, in ``episodes_started`` order."""
        self.override = torch.full((n, len(self.body_names)), -1.0, device=dev)
        """Test-time per-body command override: -1 follow the clip, 0 off, 1 on."""
        self.mix = EpisodeMix(self.episode_kind_names, self.metrics, n, dev)
        self.metrics_set_by_resample.update(self.mix.metric_names)
        self.kind_stats = EpisodeKindStats(
            kinds=tuple(k for k, share in self.configured_mix().items() if share > 0),
            num_envs=n, step_dt=env.step_dt, device=dev)
        """The per-kind contact and failure statistics of the log window (``Kind/...``)."""
        self._kind_tables = (self.draw.kind_table(self.episode_kind_names),
                             self.draw.kind_table(self.kind_stats.kinds))
        """The one-hot of every kind and of the counted kinds per ``EpisodeDraw.kind_code``."""
        self.start_clearance: StartClearance | None = start_clearance_of(
            cfg.start_clearance, env, self.metrics)
        """Moves reset robots out of the objects (``sim/start_clearance.py``); None: off."""

    def _init_contact_clips(self, cfg: ContactMotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        """The labels and objects of the loaded clips (the attributes declared above)."""
        raise NotImplementedError

    def _episode_draw(self, cfg: ContactMotionCommandCfg) -> EpisodeDraw:
        """The augmentation probabilities of ``cfg`` (no far draw without far clips)."""
        return EpisodeDraw(self.num_envs, self.device, cfg.stand_ratio, cfg.p_remove,
                           cfg.p_far if len(self.clips) > 1 else 0.0, cfg.p_flip)

    # ------------------------------------------------------------------ episode kind
    @property
    def stand(self) -> torch.Tensor:
        """(N,) bool: a stand episode (reference held at frame 0, object in place)."""
        return self.draw.stand

    @property
    def removed(self) -> torch.Tensor:
        """(N,) bool: the objects parked out of reach, every label 0."""
        return self.draw.removed

    @property
    def flip(self) -> torch.Tensor:
        """(N,) bool: the task labels flipped."""
        return self.draw.flip

    @property
    def stand_steps_left(self) -> torch.Tensor:
        """(N,) control steps left in each stand episode."""
        return self.draw.stand_steps_left

    @property
    def far(self) -> torch.Tensor:
        """(N,) bool: the world follows far keypoints."""
        raise NotImplementedError

    @property
    def num_clips(self) -> int:
        """1 + the far variants of the (focused) clip."""
        raise NotImplementedError

    @property
    def episodes_started(self) -> torch.Tensor:
        """Episodes started per kind (``episode_kind_names``) since the env was built."""
        return self.mix.episodes_started

    def _episode_kinds(self) -> dict[str, torch.Tensor]:
        """(N,) bool per kind of episode, each world in exactly one."""
        return self.draw.kinds(~self.far)

    def _kind_one_hot(self, counted: bool) -> torch.Tensor:
        """(N, K) float: each world's kind of episode as a one-hot over every kind
        (``episode_kind_names``) or over those the statistics count (``counted``)."""
        return self._kind_tables[counted][self.draw.kind_code(self.far)]

    def configured_mix(self) -> dict[str, float]:
        """The share of each kind of episode the probabilities give."""
        return self.draw.configured_mix()

    # ------------------------------------------------------------------ labels
    @property
    def target_labels(self) -> torch.Tensor:
        """(N, B, P) the commanded c̄ this step, augmentations applied."""
        raise NotImplementedError

    @property
    def world_task_mask(self) -> torch.Tensor:
        """(B, P) or (N, B, P): the task pairs of the labels each world is given."""
        return self.task_mask

    @property
    def contact_command(self) -> torch.Tensor:
        """(N, B) the conditioning vector c̄[t, b] = max over parts."""
        return shared(self, "contact_command", lambda: self.target_labels.amax(dim=-1))

    def set_contact_override(
        self, value: float | None, bodies: Sequence[str] | None = None
    ) -> None:
        """Test time: force the task labels of ``bodies`` (default all task bodies) on (1)
        or off (0); None follows the clip again."""
        idx = override_indices(self.body_names, bodies)
        self.override[:, idx] = -1.0 if value is None else float(value)

    # ------------------------------------------------------------------ object
    @property
    def object_pose_w(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Per world: the pose of the object its motion moves."""
        return self.placement.pose_w(self.motion)

    def _write_object(self, env_mask: torch.Tensor) -> None:
        """The objects of the worlds in ``env_mask`` where the followed trajectory has them
        at the current frame (at rest), or parked."""
        self.placement.write(env_mask, self.motion, self.frame, self.removed)

    # ------------------------------------------------------------------ steps
    def refresh_state(self) -> None:
        """After the physics: the motion command's update, then this step's task-pair
        contacts against the labels the policy was given, counted per kind of episode."""
        super().refresh_state()
        self.kind_stats.count_step(self._kind_one_hot(counted=True), self.target_labels,
                                   in_contact(self.env, self.contacts), self.world_task_mask)

    def _last_frames(self) -> torch.Tensor | int:
        """The last frame of the clip each world follows."""
        raise NotImplementedError

    def _update(self) -> None:
        """Advance the reference by one frame; stand episodes stay at frame 0."""
        torch.clamp(self.time_steps + 1, max=self._last_frames(), out=self.time_steps)
        self.time_steps.masked_fill_(self.stand, 0)
        self.draw.count_stand_step()
        self.refresh_frame()

    @property
    def at_end(self) -> torch.Tensor:
        """The clip's last frame, or a stand episode's drawn length, reached."""
        return (self.time_steps >= self._last_frames()) | self.stand_over

    @property
    def stand_over(self) -> torch.Tensor:
        """(N,) bool: a stand episode that has lasted its drawn length."""
        return self.draw.stand_over

    def _start_frames(self, frames: torch.Tensor) -> torch.Tensor:
        """Stand episodes start at frame 0 (and last the frames left from ``frames``)."""
        return self.draw.start_frames(frames, self._last_frames())

    # ------------------------------------------------------------------ resets
    def _count_ends(self, env_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The episodes of ``env_mask`` that ended (not a build or a tool's reset) and of
        those the failed ones, counted per kind of episode."""
        env = self.env
        ended = env_mask & (env.episode_length_buf > 0)
        failed = ended & env.termination_manager.terminated
        self.kind_stats.count_episodes(self._kind_one_hot(counted=True), ended, failed,
                                       env.episode_length_buf)
        return ended, failed

    def _place_and_count(self, env_mask: torch.Tensor) -> None:
        """Once the reference state of the worlds in ``env_mask`` is written: their objects
        placed (or parked), the robots moved out of them, and their episode kinds recorded
        in the per-episode metrics and the counts of episodes started."""
        self._write_object(env_mask)
        self.draw.begin_stand(env_mask)
        if self.start_clearance is not None:
            self.start_clearance.apply(env_mask, self.write_reference_state_without_noise)
        self.mix.count_starts(self._kind_one_hot(counted=False),
                              self.clip_inflation[self.clip_index],
                              env_mask)

    def window_logs(self) -> dict[str, torch.Tensor]:
        """``Mix/<kind>`` (``episode_mix.py``) and ``Kind/...`` (``episode_kind_stats.py``)
        of the window."""
        return {**self.mix.window_logs(), **self.kind_stats.window_logs()}

    def run_record(self, earlier: Mapping[str, Any]) -> dict[str, Any]:
        """``training_mix``: the configured and started shares of each kind of episode."""
        return self.mix.run_record(self.configured_mix(), earlier)

    # ------------------------------------------------------------------ tools
    def _follow(self, env_mask: torch.Tensor, far: bool) -> None:
        """The worlds in ``env_mask`` follow the near or the evaluation far keypoints of
        the (focused) clip from their time step."""
        raise NotImplementedError

    def _check_far(self, far: bool) -> None:
        if far and self.num_clips < 2:
            raise ContactMimicError(f"{self._followed_name()} has no far (inflated-geometry) "
                                    "clip")

    def _followed_name(self) -> str:
        return "this task"

    def start_episode(self, env_mask: torch.Tensor, frame: int = 0, far: bool = False,
                      flip: bool = False, removed: bool = False) -> None:
        """Put the worlds in ``env_mask`` at ``frame`` of one trajectory set (evaluation:
        near/far keypoints x label on/off, or the object removed), exactly on the reference
        (no reset noise). Far keypoints are those of ``eval_far_index``. The caller then
        refreshes kinematics (``eval.rollout`` does)."""
        self._check_far(far)
        self._follow(env_mask, far)
        self.draw.set_kind(env_mask, flip, removed)
        self.start_at(env_mask, frame)
        self._write_object(env_mask)

    def switch_trajectory(self, env_mask: torch.Tensor, far: bool, removed: bool) -> None:
        """Mid-episode (the viewer): follow the near or far (``eval_far_index``) keypoints
        from the same time step, and park or restore the object, without moving the robot.
        A restored object goes where the followed trajectory has it now. The caller then
        refreshes kinematics (``env.refresh_after_state_write``)."""
        self._check_far(far)
        self._follow(env_mask, far)
        self.refresh_frame()
        moved = env_mask & (self.removed != removed)
        self.removed.masked_fill_(env_mask, removed)
        self._write_object(moved)
