"""One policy over several processes of one host: the process group of a ``torchrun`` launch.

``torchrun --nproc-per-node N -m contactmimic.cli.train --distributed ...`` starts N ranks and
sets ``WORLD_SIZE``, ``RANK``, ``LOCAL_RANK``, ``MASTER_ADDR`` and ``MASTER_PORT``. Each rank
simulates its own worlds on its own device (``cuda:LOCAL_RANK``, or the CPU) with its own
seed (seed + rank). This module starts the process group (NCCL on GPUs, gloo on the CPU)
before the runner is built; rsl-rl's multi-GPU path (``ContactMimicRunner`` takes the group
as it is) then broadcasts rank 0's parameters, averages the gradients and the observation
normaliser's statistics, and writes logs and checkpoints on rank 0 only.
"""

from __future__ import annotations

import atexit
import os
import sys
from dataclasses import dataclass
from typing import Any

from contactmimic.errors import ContactMimicError

LAUNCH = "torchrun --nproc-per-node N -m contactmimic.cli.train --distributed ..."
"""The launch command the errors name."""

TORCHRUN_VARS = ("WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT")


class DistributedError(ContactMimicError):
    """A distributed launch that is missing or does not fit the machine."""


@dataclass(frozen=True)
class DistContext:
    """Where this process stands in the run: its rank, the world size and its device."""

    rank: int = 0
    local_rank: int = 0
    world_size: int = 1
    device: str = "cpu"
    backend: str | None = None
    """``nccl`` or ``gloo`` when a process group was started, else None."""

    @property
    def is_main(self) -> bool:
        """Rank 0: the one process that writes the run folder and prints progress."""
        return self.rank == 0

    def record(self) -> dict[str, object]:
        """What ``run.json`` keeps of the launch."""
        return {"world_size": self.world_size, "backend": self.backend,
                "seeds": "seed + rank"}


def torchrun_command(nproc: int, argv: list[str]) -> list[str]:
    """``torchrun --standalone --nproc-per-node nproc -m contactmimic.cli.train argv`` with
    this interpreter (what ``cm-train --distributed --nproc-per-node N`` runs)."""
    return [sys.executable, "-m", "torch.distributed.run", "--standalone",
            f"--nproc-per-node={nproc}", "-m", "contactmimic.cli.train", *argv]


def launched_by_torchrun() -> bool:
    return all(name in os.environ for name in TORCHRUN_VARS)


def check_launch(distributed: bool, device: str | None, nproc: int | None = None,
                 argv: list[str] | None = None) -> None:
    """Before any heavy import: with ``nproc`` outside torchrun, replace this process by the
    torchrun launch of ``argv``; refuse a launch that does not fit ``--distributed``."""
    if distributed and device is not None and device.startswith("cuda:"):
        raise DistributedError(
            f"--device {device}: with --distributed every rank uses cuda:LOCAL_RANK; pass "
            "--device cuda (or choose the cards with CUDA_VISIBLE_DEVICES)")
    if nproc and not launched_by_torchrun():
        command = torchrun_command(nproc, list(argv or []))
        os.execv(command[0], command)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if not distributed:
        if world > 1:
            raise DistributedError(
                f"started as one of {world} torchrun processes without --distributed (each "
                f"would train its own policy); add --distributed: {LAUNCH}")
        return
    if not launched_by_torchrun():
        missing = ", ".join(v for v in TORCHRUN_VARS if v not in os.environ)
        raise DistributedError(
            f"--distributed needs the process group that torchrun starts ({missing} not set); "
            f"launch it as: {LAUNCH} (or cm-train --distributed --nproc-per-node N ...)")


def setup_distributed(distributed: bool, device: str | None) -> DistContext:
    """The process's device and rank; with ``distributed``, the started process group.

    ``device`` is the ``--device`` argument: with ``distributed`` only its kind counts
    (``cuda``, the default where a GPU is visible, means ``cuda:LOCAL_RANK``; ``cpu`` means
    gloo on the CPU, for tests and for machines without GPUs).
    """
    from contactmimic.sim.simulator import resolve_device

    check_launch(distributed, device)
    if not distributed:
        return DistContext(device=resolve_device(device))
    import torch
    import torch.distributed as dist

    world, rank = int(os.environ["WORLD_SIZE"]), int(os.environ["RANK"])
    local_rank = int(os.environ["LOCAL_RANK"])
    kind = resolve_device(device)
    if kind.startswith("cuda"):
        cards = torch.cuda.device_count()
        if local_rank >= cards:
            raise DistributedError(
                f"rank with LOCAL_RANK {local_rank} but only {cards} GPU(s) visible; pass "
                f"--nproc-per-node {cards} or fewer")
        torch.cuda.set_device(local_rank)
        device, backend = f"cuda:{local_rank}", "nccl"
    else:
        device, backend = "cpu", "gloo"
    if not dist.is_initialized():
        bind: dict[str, Any] = {"device_id": torch.device(device)} if backend == "nccl" else {}
        dist.init_process_group(backend=backend, rank=rank, world_size=world, **bind)
        atexit.register(_teardown)
    return DistContext(rank=rank, local_rank=local_rank, world_size=world, device=device,
                       backend=backend)


def _teardown() -> None:
    import torch.distributed as dist

    if dist.is_initialized():
        dist.destroy_process_group()
