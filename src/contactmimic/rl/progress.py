"""One progress line per PPO iteration instead of rsl-rl's multi-line block.

``rl/rsl_rl_hooks.py::HookedLogger`` reads the numbers off rsl-rl's logger and calls
``report_iteration`` on rank 0 (the one rank with a log writer)."""

from __future__ import annotations

import datetime
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from contactmimic.utils.kernel_notice import kernels_ready

WARN_AFTER = 3
"""Iterations timed before the run's length is judged (the first compiles kernels)."""
LONG_RUN_S = 86400.0
"""A run whose ETA exceeds this (a day) is pointed out."""


@dataclass(frozen=True)
class IterationStats:
    """One logged iteration, as the progress line shows it."""

    it: int
    start_it: int
    total_it: int
    it_time: float
    """Seconds of this iteration (rollout and update)."""
    steps: int
    """Env steps of one iteration over the worlds of all ranks (rsl-rl's total does too)."""
    tot_time: float
    """Seconds of the iterations of this ``learn`` call so far, this one included."""
    rewards: Sequence[float]
    """Returns of the recently ended episodes."""
    lengths: Sequence[float]
    """Lengths (steps) of the recently ended episodes."""


def long_run_warning(eta_s: float, total_it: int) -> str | None:
    """A warning line when the remaining time exceeds ``LONG_RUN_S`` (e.g. the task's
    30,000 iterations on a CPU), else None."""
    if eta_s <= LONG_RUN_S:
        return None
    return (f"warning: at this pace the {total_it} iterations end in "
            f"{datetime.timedelta(seconds=int(eta_s))}; pass --max-iterations N for a "
            "shorter run (Ctrl-C saves a checkpoint to --resume from)")


def progress_line(s: IterationStats) -> str:
    """``it N/M | steps/s | mean reward | episode length | iter | ETA``."""
    done = s.it + 1 - s.start_it
    eta = s.tot_time / max(done, 1) * (s.total_it - s.start_it - done)
    rew = statistics.mean(s.rewards) if s.rewards else float("nan")
    length = statistics.mean(s.lengths) if s.lengths else float("nan")
    return (
        f"it {s.it + 1:>6}/{s.total_it} | {s.steps / max(s.it_time, 1e-9):>9.0f} steps/s | "
        f"mean reward {rew:8.3f} | episode length {length:7.1f} | "
        f"iter {s.it_time:6.2f}s | ETA {datetime.timedelta(seconds=int(eta))}"
    )


def report_iteration(s: IterationStats) -> None:
    """Print the progress line; once the first iterations are timed, a warning when the
    run would take longer than a day."""
    kernels_ready()  # the first iteration compiled them: say it is done
    print(progress_line(s), flush=True)
    done = s.it + 1 - s.start_it
    if done == WARN_AFTER or (done < WARN_AFTER and s.it + 1 == s.total_it):
        warning = long_run_warning(s.tot_time / done * (s.total_it - s.it - 1), s.total_it)
        if warning:
            print(warning, flush=True)
