"""One world of a task env driven by a policy, with the viewer's controls as methods.

Nothing here knows about the browser: the GUI (``controls.py``) calls these methods, and
the unit tests call them directly. Every method touches the env, so they must all run on
the thread that steps it (``server.py`` queues GUI events for that thread).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.envs.episode_start import start_episodes
from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_protocols import ContactReference, ReferenceCommand
from contactmimic.rl.playback import PlayTrajectory, clip_start
from contactmimic.rl.policy_loader import PlaySettings, load_policy

if TYPE_CHECKING:
    from pathlib import Path

    from contactmimic.envs.rl_env import ManagerBasedRLEnv

CONTACT_MODES = ("clip", "on", "off")
"""Per-body contact command: follow the clip's labels, force on, force off."""

CONTACT_THRESHOLD_N = 1.0
"""A body is in contact when its net force on a part is above this (the env's c(b, p))."""

VIEWER_SETTINGS = PlaySettings(num_envs=1, obs_noise=False, physics=None)
"""The env a viewer plays a policy in: one world and no observation noise, so the policy
sees exactly the command the user sets (noise would also blur a toggle's effect)."""


@dataclass
class WorldState:
    """What the page draws for one step, copied to the host."""

    xpos: np.ndarray  # (nbody, 3)
    xquat: np.ndarray  # (nbody, 4) w, x, y, z
    keypoints: np.ndarray  # (K, 3) reference keypoints where the clip has them
    time_step: int
    num_frames: int
    commanded: np.ndarray | None = None  # (B,) contact command of the contact bodies
    clip_label: np.ndarray | None = None  # (B,) what the clip alone would command
    force: np.ndarray | None = None  # (B,) net contact force on the object (N), summed parts
    touching: np.ndarray | None = None  # (B,) any part above CONTACT_THRESHOLD_N


class PolicySession:
    """Plays a policy in world 0 of ``env`` (built with one world). Episodes that end
    (time-out or failure) restart at frame 0 with the current settings."""

    def __init__(self, env: ManagerBasedRLEnv, policy: Callable[[Any], torch.Tensor]) -> None:
        if env.num_envs != 1:
            raise ContactMimicError("the viewer runs one world; build the env with num_envs=1")
        self.env = env
        self.policy = policy
        self.command = env.command_manager.find(ReferenceCommand)
        self._contact = (self.command if isinstance(self.command, ContactReference)
                         and env.scene.contacts is not None else None)
        self.has_contacts = self._contact is not None
        self.everyone = torch.ones(1, dtype=torch.bool, device=env.device)
        self.far = False
        self.removed = False
        self.steps = 0
        self.modes: dict[str, str] = {b: "clip" for b in self.contact_bodies}
        self.restart()

    @classmethod
    def from_checkpoint(cls, checkpoint: str | Path, device: str,
                        settings: PlaySettings = VIEWER_SETTINGS) -> PolicySession:
        """A session of a trained policy (a run's checkpoint or a shipped ``policy.pt``)
        in the env it was trained for (``rl/policy_loader.py``)."""
        loaded = load_policy(checkpoint, device, settings)
        return cls(loaded.env, loaded.policy)

    # ------------------------------------------------------------------ contact bodies
    @property
    def contact_term(self) -> ContactReference:
        """The contact command (contact tasks only)."""
        if self._contact is None:
            raise ContactMimicError("this task has no contact command or object")
        return self._contact

    @property
    def contact_bodies(self) -> tuple[str, ...]:
        """The bodies a user can command: the task's bodies and every body the clip labels
        (in the command's body order); none for a tracking-only task."""
        if not self.has_contacts:
            return ()
        cmd = self.contact_term
        labelled = cmd.ref_labels.amax(dim=(0, 2)) > 0
        task = cmd.task_mask.amax(dim=1) > 0
        keep = (labelled | task).tolist()
        return tuple(b for b, k in zip(cmd.body_names, keep, strict=True) if k)

    @property
    def task_bodies(self) -> tuple[str, ...]:
        if not self.has_contacts:
            return ()
        return tuple(self.contact_term.clip.metadata["target_bodies"])

    def modes_for(self, body: str) -> tuple[str, ...]:
        """The command forces the task labels (task bodies x task parts), so "on" exists for
        the task's bodies only; the others can follow the clip or be forced off."""
        return CONTACT_MODES if body in self.task_bodies else ("clip", "off")

    def set_contact(self, body: str, mode: str) -> None:
        """Command ``body``'s contact; the policy sees it in the next step's observation."""
        if body not in self.modes:
            raise ContactMimicError(
                f"unknown contact body {body!r}; choose from {', '.join(self.modes)}")
        if mode not in self.modes_for(body):
            raise ContactMimicError(
                f"contact mode {mode!r} is not available for {body}; choose from "
                f"{', '.join(self.modes_for(body))}")
        value = None if mode == "clip" else float(mode == "on")
        self.contact_term.set_contact_override(value, [body])
        self.modes[body] = mode

    def set_all_contacts(self, mode: str) -> None:
        """"on" forces the task's bodies on and leaves the others as they are."""
        for body in self.modes:
            if mode in self.modes_for(body):
                self.set_contact(body, mode)

    def next_mode(self, body: str) -> str:
        modes = self.modes_for(body)
        return modes[(modes.index(self.modes[body]) + 1) % len(modes)]

    # ------------------------------------------------------------------ trajectory
    @property
    def has_far(self) -> bool:
        return self.has_contacts and self.contact_term.num_clips > 1

    def set_trajectory(self, far: bool, removed: bool) -> None:
        """Near or far keypoints and the object present or removed, from this time step on
        (the robot is not moved)."""
        if not self.has_contacts:
            raise ContactMimicError("this task has no object or far keypoints")
        self.contact_term.switch_trajectory(self.everyone, far, removed)
        self.env.refresh_after_state_write(self.everyone)
        self.far, self.removed = far, removed

    # ------------------------------------------------------------------ playback
    def restart(self) -> None:
        """Frame 0, exactly on the reference, with the current keypoints, object and
        contact commands."""
        place = clip_start(self.env, PlayTrajectory(far=self.far, removed=self.removed))
        self.obs = start_episodes(self.env, place)  # the first action sees this state

    def step(self) -> bool:
        """One policy step; True when the episode ended (and was restarted)."""
        with torch.inference_mode():
            actions = self.policy(self.obs)
            self.obs, _, dones, _ = self.env.step(actions)
        self.steps += 1
        if bool(dones[0]):
            self.restart()
            return True
        return False

    @property
    def contact_command(self) -> np.ndarray:
        """(B,) the contact command of world 0 over ``contact_bodies``."""
        cmd = self.contact_term
        idx = [cmd.body_names.index(b) for b in self.contact_bodies]
        return cmd.contact_command[0, idx].detach().cpu().numpy()

    def state(self) -> WorldState:
        env, cmd = self.env, self.command
        out = WorldState(
            xpos=env.sim.xpos[0].detach().cpu().numpy(),
            xquat=env.sim.xquat[0].detach().cpu().numpy(),
            keypoints=cmd.body_pos_w[0].detach().cpu().numpy(),
            time_step=int(cmd.time_steps[0]),
            num_frames=int(cmd.num_frames),
        )
        if self._contact is not None:
            idx = [self._contact.body_names.index(b) for b in self.contact_bodies]
            contacts = self._contact.contacts
            view = [contacts.contact_bodies.index(b) for b in self.contact_bodies]
            force = contacts.force()[0, view].detach().cpu().numpy()
            out.commanded = self.contact_command
            out.clip_label = self._clip_labels()[idx]
            out.force = force.sum(-1)
            out.touching = np.asarray((force > CONTACT_THRESHOLD_N).any(-1), dtype=bool)
        return out

    def _clip_labels(self) -> np.ndarray:
        """(B,) the command without any override (what "follow the clip" would give)."""
        cmd = self.contact_term
        saved = cmd.override.clone()
        cmd.override.fill_(-1.0)
        try:
            return cmd.contact_command[0].detach().cpu().numpy()
        finally:
            cmd.override.copy_(saved)
