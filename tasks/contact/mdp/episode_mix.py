"""How many episodes of each kind a contact command started: per episode (the command's
metrics ``variant_<kind>`` and ``far_inflation_m``), per log window (``Mix/<kind>``: the
share of each kind among the episodes started in the window, what the policy was taught)
and over the run (``training_mix`` in run.json, summed over the pieces of a resumed run)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch


class EpisodeMix:
    """The counts of episodes started per kind (``kind_names`` order)."""

    def __init__(self, kind_names: Sequence[str], metrics: dict[str, torch.Tensor],
                 num_envs: int, device: torch.device | str) -> None:
        """The per-episode values are added to the command's ``metrics``."""
        self.kind_names = tuple(kind_names)
        self.metrics = metrics
        self._variants = torch.zeros(len(self.kind_names), num_envs, device=device)
        """(K, N) the per-episode kind of each world: ``variant_<kind>`` is its row."""
        for v, row in zip(self.kind_names, self._variants, strict=True):
            metrics[f"variant_{v}"] = row
        metrics["far_inflation_m"] = torch.zeros(num_envs, device=device)
        """Inflation of the followed far variant per world (0 near), logged per episode."""
        self.metric_names = (*(f"variant_{v}" for v in self.kind_names), "far_inflation_m")
        """The metrics ``count_starts`` writes, for every world."""
        k = len(self.kind_names)
        self.episodes_started = torch.zeros(k, device=device)
        """Episodes started per kind since the env was built."""
        self._started_in_window = torch.zeros(k, device=device)
        self._window_mix = torch.zeros(k, device=device)

    def count_starts(self, kinds: torch.Tensor, inflation_m: torch.Tensor,
                     env_mask: torch.Tensor) -> None:
        """The episodes the worlds in ``env_mask`` start: ``kinds`` (N, K) the one-hot of
        each world's kind (``kind_names`` order), ``inflation_m`` (N,) the inflation of
        each world's followed clip."""
        self._variants.copy_(kinds.T)
        self.metrics["far_inflation_m"].copy_(inflation_m)
        started = self._variants @ env_mask.float()
        self._started_in_window.add_(started)
        self.episodes_started.add_(started)

    def window_logs(self) -> dict[str, torch.Tensor]:
        """``Mix/<kind>`` of the window, then a new window; a window without a start
        repeats the last shares."""
        total = self._started_in_window.sum()
        mix = self._started_in_window / total.clamp(min=1.0)
        self._window_mix.copy_(torch.where(total > 0, mix, self._window_mix))
        self._started_in_window.zero_()
        return {f"Mix/{v}": self._window_mix[i] for i, v in enumerate(self.kind_names)}

    def run_record(self, configured: Mapping[str, float],
                   earlier: Mapping[str, Any]) -> dict[str, Any]:
        """``training_mix``: the ``configured`` share of each kind and the share actually
        started, over every piece of the run (``earlier``: the resumed run's record)."""
        counts = dict(zip(self.kind_names, self.episodes_started.cpu().tolist(), strict=True))
        for k, v in ((earlier.get("training_mix") or {}).get("episodes_started") or {}).items():
            counts[k] = counts.get(k, 0.0) + float(v)
        total = sum(counts.values())
        return {"training_mix": {
            "configured": {k: round(v, 4) for k, v in configured.items()},
            "started": {k: round(v / max(total, 1.0), 4) for k, v in counts.items()},
            "episodes_started": {k: int(v) for k, v in counts.items()}}}
