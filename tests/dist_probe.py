"""cm-train under torchrun, for tests/test_distributed.py: each rank also saves its view of
the run (actor parameters before and after ``learn``, env steps, seed, observations) to
``$PROBE_DIR/rank<R>.pt``. The product code is run unchanged; only ``learn`` is wrapped.
Without torchrun (one process, tests/test_cli.py) it writes ``rank0.pt``."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import torch

from contactmimic.cli import train
from contactmimic.rl.runner import ContactMimicRunner

_learn = ContactMimicRunner.learn


def _actor(runner: ContactMimicRunner) -> dict[str, torch.Tensor]:
    return {k: v.detach().cpu().clone() for k, v in runner.alg.save()["actor_state_dict"].items()}


def learn(self: ContactMimicRunner, *args: Any, **kwargs: Any) -> None:
    before = _actor(self)
    _learn(self, *args, **kwargs)
    obs = self.env.get_observations()
    rank = os.environ.get("RANK", "0")
    torch.save({
        "rank": int(rank),
        "device": self.device,
        "seed": self.env.cfg.seed,
        "steps": self.env.common_step_counter,
        "iteration": self.current_learning_iteration,
        "before": before,
        "after": _actor(self),
        "obs": {k: v.detach().cpu().clone() for k, v in obs.items()},
    }, Path(os.environ["PROBE_DIR"]) / f"rank{rank}.pt")


ContactMimicRunner.learn = learn  # type: ignore[method-assign]

if __name__ == "__main__":
    sys.argv[0] = "cm-train"
    raise SystemExit(train.entry())
