"""One progress line per PPO iteration instead of rsl-rl's multi-line block."""

from __future__ import annotations

import contextlib
import datetime
import io
import statistics

import torch
from rsl_rl.utils.logger import Logger

from contactmimic.utils.kernel_notice import kernels_ready

WARN_AFTER = 3
"""Iterations timed before the run's length is judged (the first compiles kernels)."""
LONG_RUN_S = 86400.0
"""A run whose ETA exceeds this (a day) is pointed out."""


def long_run_warning(eta_s: float, total_it: int) -> str | None:
    """A warning line when the remaining time exceeds ``LONG_RUN_S`` (e.g. the task's
    30,000 iterations on a CPU), else None."""
    if eta_s <= LONG_RUN_S:
        return None
    return (f"warning: at this pace the {total_it} iterations end in "
            f"{datetime.timedelta(seconds=int(eta_s))}; pass --max-iterations N for a "
            "shorter run (Ctrl-C saves a checkpoint to --resume from)")


class ProgressLogger(Logger):
    """rsl-rl's logger (tensorboard, checkpoints, git state unchanged) printing each
    iteration as ``it N/M | steps/s | mean reward | episode length | iter | ETA``.

    Steps/s count the worlds of all ranks of a distributed run (rsl-rl's own total does
    too); only rank 0 has a writer, so only it prints. ``verbose`` prints rsl-rl's block
    instead."""

    verbose: bool = False

    def log(
        self,
        it: int,
        start_it: int,
        total_it: int,
        collect_time: float,
        learn_time: float,
        loss_dict: dict,
        learning_rate: float,
        action_std: torch.Tensor,
        rnd_weight: float | None,
        print_minimal: bool = False,
        width: int = 80,
        pad: int = 40,
    ) -> None:
        args = (it, start_it, total_it, collect_time, learn_time, loss_dict, learning_rate,
                action_std, rnd_weight, print_minimal, width, pad)
        if self.verbose:
            super().log(*args)
            return
        # rsl-rl writes the scalars and prints in one method: keep the first, drop the print.
        with contextlib.redirect_stdout(io.StringIO()):
            super().log(*args)
        if self.writer is None:
            return
        kernels_ready()  # the first iteration compiled them: say it is done
        print(self.progress_line(it, start_it, total_it, collect_time + learn_time),
              flush=True)
        done = it + 1 - start_it
        if done == WARN_AFTER or (done < WARN_AFTER and it + 1 == total_it):
            warning = long_run_warning(self.tot_time / done * (total_it - it - 1), total_it)
            if warning:
                print(warning, flush=True)

    def progress_line(self, it: int, start_it: int, total_it: int, it_time: float) -> str:
        """The line for iteration ``it`` (``tot_time`` already includes it)."""
        steps = self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size
        done = it + 1 - start_it
        eta = self.tot_time / max(done, 1) * (total_it - start_it - done)
        rew = statistics.mean(self.rewbuffer) if self.rewbuffer else float("nan")
        length = statistics.mean(self.lenbuffer) if self.lenbuffer else float("nan")
        return (
            f"it {it + 1:>6}/{total_it} | {steps / max(it_time, 1e-9):>9.0f} steps/s | "
            f"mean reward {rew:8.3f} | episode length {length:7.1f} | "
            f"iter {it_time:6.2f}s | ETA {datetime.timedelta(seconds=int(eta))}"
        )
