"""One progress line per PPO iteration instead of rsl-rl's multi-line block."""

from __future__ import annotations

import contextlib
import datetime
import io
import statistics
from typing import Any

from rsl_rl.runners import OnPolicyRunner


def install_progress_line(runner: OnPolicyRunner, verbose: bool = False) -> None:
    """Wrap the runner's logger so each iteration prints
    ``it N/M | steps/s | mean reward | episode length | ETA`` (tensorboard is untouched).
    Steps/s count the worlds of all ranks of a distributed run; only rank 0 prints."""
    logger = runner.logger
    original = logger.log

    def log(*args: Any, **kwargs: Any) -> None:
        if verbose:
            original(*args, **kwargs)
            return
        with contextlib.redirect_stdout(io.StringIO()):
            original(*args, **kwargs)
        if logger.writer is None:
            return
        it, start_it, total_it = kwargs["it"], kwargs["start_it"], kwargs["total_it"]
        it_time = kwargs["collect_time"] + kwargs["learn_time"]
        steps = runner.cfg["num_steps_per_env"] * runner.env.num_envs * logger.gpu_world_size
        done = it + 1 - start_it
        eta = logger.tot_time / max(done, 1) * (total_it - start_it - done)
        rew = statistics.mean(logger.rewbuffer) if logger.rewbuffer else float("nan")
        length = statistics.mean(logger.lenbuffer) if logger.lenbuffer else float("nan")
        print(
            f"it {it + 1:>6}/{total_it} | {steps / max(it_time, 1e-9):>9.0f} steps/s | "
            f"mean reward {rew:8.3f} | episode length {length:7.1f} | "
            f"iter {it_time:6.2f}s | ETA {datetime.timedelta(seconds=int(eta))}",
            flush=True,
        )

    logger.log = log  # type: ignore[method-assign]
