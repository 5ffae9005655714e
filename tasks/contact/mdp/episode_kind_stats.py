"""Whether a contact policy follows its label, per kind of episode, over one log window.

The reward terms of a contact task sit near their ceiling whether or not the label is
followed (an empty set of commanded contacts scores 1), so a training curve needs counts
that separate label on from label off. Per kind of episode (``near_on``, ``near_off``,
``far_off``, ``far_on``, ``removed``, ``stand``) and per log window (one rollout):

- ``Kind/<kind>/hit_rate``: of the task pairs (target body x target part) whose label is
  on, the share in contact (|F| > 1 N), over every step of the window;
- ``Kind/<kind>/false_contact``: of the task pairs whose label is off, the share in contact;
- ``Kind/<kind>/failure_rate``: of the episodes of that kind that ended in the window, the
  share ended by a termination (not the time-out);
- ``Kind/<kind>/episode_length_s``: their mean length;
- ``Kind/<kind>/step_share``: the share of the window's env steps (world-steps) taken by
  episodes of that kind, what the policy is taught (a short kind of episode gets fewer steps
  than its share of episodes).

Counts are pair-steps: a step with two task pairs labelled on counts twice. A rate whose
count is zero in a window repeats the last window's value (NaN before the first). Only the
kinds that can carry the label on have a hit rate, and the removed kind (its object out of
reach) no false-contact rate. Everything stays on the device: a few tensor ops per step.
"""

from __future__ import annotations

import torch

LABEL_ON_KINDS = ("near_on", "far_on")
"""The kinds whose task labels are on where the clip's are."""
NO_OBJECT_KINDS = ("removed",)
"""The kinds without an object to touch."""


class EpisodeKindStats:
    """Window sums of task-pair contacts and episode ends per kind of episode."""

    def __init__(self, kinds: tuple[str, ...], num_envs: int, step_dt: float,
                 device: str | torch.device) -> None:
        self.kinds = kinds
        """The kinds counted (those the task's probabilities can draw)."""
        self.step_dt = step_dt
        k = len(kinds)
        self.pair_steps = torch.zeros(k, 4, device=device)
        """(K, 4) per kind: task pair-steps labelled on, of those in contact, labelled off,
        of those in contact."""
        self.episodes = torch.zeros(k, 3, device=device)
        """(K, 3) per kind: episodes ended, of those failed, their summed length (steps)."""
        self.world_steps = torch.zeros(k, device=device)
        """(K,) per kind: world-steps counted in the window."""
        self._last = torch.full((k, 4), float("nan"), device=device)
        self._last_share = torch.full((k,), float("nan"), device=device)
        self._names = [self._rate_names(kind) for kind in kinds]

    @staticmethod
    def _rate_names(kind: str) -> tuple[str | None, ...]:
        """Log names of the (hit, false contact, failure, length) values of ``kind``; None
        where the value does not exist for that kind."""
        base = f"Kind/{kind}/"
        return (base + "hit_rate" if kind in LABEL_ON_KINDS else None,
                base + "false_contact" if kind not in NO_OBJECT_KINDS else None,
                base + "failure_rate", base + "episode_length_s")

    def _one_hot(self, kinds: dict[str, torch.Tensor] | torch.Tensor) -> torch.Tensor:
        """(N, K) float: ``kinds`` as it is when a tensor (the one-hot already, e.g. a
        ``EpisodeDraw.kind_table`` row per world), else its masks of ``self.kinds``."""
        if isinstance(kinds, torch.Tensor):
            return kinds
        return torch.stack([kinds[k] for k in self.kinds], dim=1).float()  # (N, K)

    def count_step(self, kinds: dict[str, torch.Tensor] | torch.Tensor, labels: torch.Tensor,
                   contact: torch.Tensor, task_mask: torch.Tensor) -> None:
        """Add one step: ``labels`` (N, B, P) the commanded labels the policy was given,
        ``contact`` (N, B, P) bool the actual contacts, ``task_mask`` (B, P) the task
        pairs; ``kinds`` maps each kind to its (N,) bool world mask, or is their (N, K) one-hot."""
        task = task_mask > 0.5
        labelled = labels > 0.5
        on, off = labelled & task, ~labelled & task
        counts = torch.stack((on, on & contact, off, off & contact), dim=1).sum((2, 3))
        hot = self._one_hot(kinds)
        self.pair_steps.add_(hot.T @ counts.float())
        self.world_steps.add_(hot.sum(0))

    def count_episodes(self, kinds: dict[str, torch.Tensor] | torch.Tensor, ended: torch.Tensor,
                       failed: torch.Tensor, length_steps: torch.Tensor) -> None:
        """Add the episodes of ``ended`` (N,) bool worlds; ``failed`` those of them ended
        by a termination, ``length_steps`` (N,) the episode lengths in control steps."""
        values = torch.stack((ended, failed, length_steps * ended), dim=1).float()
        self.episodes.add_(self._one_hot(kinds).T @ values)

    def window_logs(self) -> dict[str, torch.Tensor]:
        """The window's rates per kind (``Kind/...``), then a new window."""
        p, e = self.pair_steps, self.episodes
        num = torch.stack((p[:, 1], p[:, 3], e[:, 1], e[:, 2] * self.step_dt), dim=1)
        den = torch.stack((p[:, 0], p[:, 2], e[:, 0], e[:, 0]), dim=1)
        rates = num / den.clamp(min=1.0)
        self._last.copy_(torch.where(den > 0, rates, self._last))
        steps = self.world_steps.sum()
        self._last_share.copy_(torch.where(steps > 0, self.world_steps / steps.clamp(min=1.0),
                                           self._last_share))
        self.pair_steps.zero_()
        self.episodes.zero_()
        self.world_steps.zero_()
        logs: dict[str, torch.Tensor] = {}
        for i, names in enumerate(self._names):
            for j, name in enumerate(names):
                if name is not None:
                    logs[name] = self._last[i, j]
            logs[f"Kind/{self.kinds[i]}/step_share"] = self._last_share[i]
        return logs
