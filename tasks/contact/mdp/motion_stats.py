"""Per-motion statistics of a log window (one rollout), for a policy of several motions:

- ``Motion/<name>/success_rate``: of the episodes of that motion that ended in the window,
  the share that ran out their time (not ended by a termination);
- ``Motion/<name>/episode_length_s``: their mean length;
- ``Motion/<name>/error_body_pos`` (m) and ``error_joint_pos`` (rad): the tracking errors
  averaged over the motion's world-steps of the window;
- ``Motion/<name>/episodes``: how many of its episodes started in the window.

Everything stays on device (matrix products of one-hot motion masks); a window without an
ended episode (or step) of a motion repeats its last values."""

from __future__ import annotations

from collections.abc import Sequence

import torch

STEP_ERRORS = ("error_body_pos", "error_joint_pos")


class MotionStats:
    def __init__(self, names: Sequence[str], num_envs: int, step_dt: float,
                 device: torch.device | str) -> None:
        self.names = tuple(names)
        self.step_dt = step_dt
        m = len(self.names)
        self.episodes = torch.zeros(m, 3, device=device)
        """Per motion: ended, failed, summed length (steps) of the window's episodes."""
        self.steps = torch.zeros(m, 1 + len(STEP_ERRORS), device=device)
        """Per motion: world-steps and summed errors of the window."""
        self.started = torch.zeros(m, device=device)
        self._last = torch.zeros(m, 2 + len(STEP_ERRORS), device=device)
        self._eye = torch.eye(m, device=device)

    def one_hot(self, motion: torch.Tensor) -> torch.Tensor:
        return self._eye[motion]  # (N, M)

    def count_step(self, motion: torch.Tensor, errors: Sequence[torch.Tensor]) -> None:
        """One step of every world: ``motion`` (N,) the motions, ``errors`` (N,) each of
        ``STEP_ERRORS``."""
        values = torch.stack([torch.ones_like(errors[0]), *errors], dim=1)
        self.steps.add_(self.one_hot(motion).T @ values)

    def count_episodes(self, motion: torch.Tensor, ended: torch.Tensor, failed: torch.Tensor,
                       length_steps: torch.Tensor) -> None:
        values = torch.stack((ended.float(), failed.float(), length_steps.float() * ended), 1)
        self.episodes.add_(self.one_hot(motion).T @ values)

    def count_starts(self, motion: torch.Tensor, started: torch.Tensor) -> None:
        self.started.add_(self.one_hot(motion).T @ started.float())

    def window_logs(self) -> dict[str, torch.Tensor]:
        e, s = self.episodes, self.steps
        num = torch.cat((e[:, :1] - e[:, 1:2], e[:, 2:3] * self.step_dt, s[:, 1:]), dim=1)
        den = torch.cat((e[:, :1], e[:, :1], s[:, :1].expand(-1, len(STEP_ERRORS))), dim=1)
        rates = num / den.clamp(min=1.0)
        self._last.copy_(torch.where(den > 0, rates, self._last))
        logs: dict[str, torch.Tensor] = {}
        keys = ("success_rate", "episode_length_s", *STEP_ERRORS)
        for i, name in enumerate(self.names):
            for j, key in enumerate(keys):
                logs[f"Motion/{name}/{key}"] = self._last[i, j]
            logs[f"Motion/{name}/episodes"] = self.started[i].clone()
        self.episodes.zero_()
        self.steps.zero_()
        self.started.zero_()
        return logs
