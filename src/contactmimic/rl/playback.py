"""Playing a policy on the clip as authored: every world starts at frame 0 of one
trajectory (the near or the far keypoints, the object present or removed), exactly on the
reference, and starts there again when its episode ends.

Training starts episodes at sampled frames and draws the paper's augmentations per episode
(object removal, far keypoints, label flips); a replay of the policy instead shows one
chosen trajectory from its start, so a video or a contact toggle (``cm-play --contact``) is
read on the keypoints the user asked for. ``cm-play`` and the viewer start episodes here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from contactmimic.envs.episode_start import restart_episodes, start_episodes
from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_protocols import ContactReference, ReferenceCommand

if TYPE_CHECKING:
    from tensordict import TensorDict

    from contactmimic.envs.rl_env import ManagerBasedRLEnv


@dataclass(frozen=True)
class PlayTrajectory:
    """Which trajectory of a contact task is played."""

    far: bool = False
    """The far (inflated-geometry) keypoints (``eval_far_index``) instead of the near ones;
    their task labels are off, as in training."""
    removed: bool = False
    """The objects the task's removal augmentation parks are out of reach, every label 0."""


def clip_start(env: ManagerBasedRLEnv, trajectory: PlayTrajectory = PlayTrajectory(),
               task: str = "this task") -> Callable[[torch.Tensor], None]:
    """``place(worlds)``: the worlds at frame 0 of ``trajectory``, on the reference, labels
    as the clip has them (no flip). A trajectory the task does not have is one error."""
    cmd = env.command_manager.find(ReferenceCommand)
    if not isinstance(cmd, ContactReference) or env.scene.contacts is None:
        if trajectory.far or trajectory.removed:
            raise ContactMimicError(
                f"{task} has no contact command and object: far keypoints and object "
                "removal are for contact tasks; play it without them")
        return lambda worlds: cmd.start_at(worlds, 0)
    if trajectory.far and cmd.num_clips < 2:
        raise ContactMimicError(
            f"{task} has no far keypoints (no inflated-geometry clip); play its near "
            "keypoints with the label off instead (cm-play --contact off)")
    contact = cmd

    def place(worlds: torch.Tensor) -> None:
        contact.start_episode(worlds, 0, far=trajectory.far, flip=False,
                              removed=trajectory.removed)

    return place


class ClipPlayback:
    """Every world of ``env`` at frame 0 of ``trajectory``; a world whose episode ended in
    a step (time-out or failure; the env has reset it at a sampled frame) is put back at
    frame 0 of the same trajectory before the next action."""

    def __init__(self, env: ManagerBasedRLEnv, trajectory: PlayTrajectory = PlayTrajectory(),
                 task: str = "this task") -> None:
        self.env = env
        self.trajectory = trajectory
        self.place = clip_start(env, trajectory, task)

    def start(self) -> TensorDict:
        """Reset every world to the trajectory's first frame; the first observations."""
        return start_episodes(self.env, self.place)

    def after_step(self, obs: TensorDict, dones: torch.Tensor) -> TensorDict:
        """The observations the next action sees: ``obs``, or, when episodes ended, those
        of their worlds put back at frame 0 (one host read of ``dones`` per step)."""
        ended = dones.bool()
        if not bool(ended.any()):
            return obs
        return restart_episodes(self.env, self.place, ended)
