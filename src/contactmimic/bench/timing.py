"""Timing blocks of device work, alone or over the ranks of a distributed run."""

from __future__ import annotations

import platform
import time
from collections.abc import Callable

import torch

from contactmimic.rl.distributed import DistContext


def sync(device: str) -> None:
    """Wait for the device's queued work (a no-op on the CPU)."""
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def slowest(seconds: float, ranks: DistContext) -> float:
    """The longest of the ranks' times (the time itself outside a distributed run)."""
    if ranks.backend is None:
        return seconds
    t = torch.tensor([seconds], dtype=torch.float64, device=ranks.device)
    torch.distributed.all_reduce(t, op=torch.distributed.ReduceOp.MAX)
    return float(t.item())


def start_together(ranks: DistContext) -> None:
    """Start a timed block on all ranks at once (a barrier; nothing outside a distributed
    run)."""
    if ranks.backend is not None:
        torch.distributed.barrier()


def timed(fn: Callable[[], object], steps: int, device: str,
          ranks: DistContext | None = None) -> float:
    """Seconds for ``steps`` calls of ``fn``, the device synchronised around the block (the
    slowest rank's time in a distributed run)."""
    ranks = ranks or DistContext(device=device)
    sync(device)
    start_together(ranks)
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    sync(device)
    return slowest(time.perf_counter() - t0, ranks)


def device_name(device: str) -> str:
    """The card's name, or the CPU's with torch's thread count."""
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    return f"CPU ({platform.processor() or platform.machine()}, {torch.get_num_threads()} threads)"
