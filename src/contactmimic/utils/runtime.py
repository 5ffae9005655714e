"""Setting up the runtime before an env: warp's kernel cache and initialisation, and a
quiet stdout (the commands' ``cli/common.py`` re-exports them; the viewer and the shipping
of a policy use them too)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def default_warp_cache() -> None:
    """One kernel cache per user, wherever a command is started (a cache per folder would
    recompile every kernel in each new folder: ~90 s on CPU); ``WARP_CACHE_PATH`` (or
    ``XDG_CACHE_HOME``) chooses another."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    os.environ.setdefault("WARP_CACHE_PATH", str(Path(base) / "contactmimic" / "warp"))


CPU_TORCH_THREADS = 1
"""torch's intra-op threads on a CPU run. The env's tensors are small (worlds x bodies) and
MuJoCo's own threads step the worlds: a second torch thread only waits for work and
competes with them for the cores (Sit-And-Squat, 64 worlds, 2 cores: env step 458 ms with
2 torch threads, 45 ms with 1; docs/benchmarks.md)."""


def cpu_torch_threads(device: str) -> None:
    """On a CPU run, torch's intra-op threads set to ``CPU_TORCH_THREADS`` (a card's run is
    left as it is)."""
    if device == "cpu":
        import torch

        torch.set_num_threads(CPU_TORCH_THREADS)


def init_warp(device: str) -> None:
    """Initialise warp before the env (and torch's CPU threads: ``cpu_torch_threads``). On a
    CPU run, warp's native note that no CUDA driver is present (printed straight to stderr)
    is not news: it is kept off the terminal so that errors stay one line."""
    import warp as wp

    cpu_torch_threads(device)

    from contactmimic.utils import kernel_notice

    wp.config.quiet = True
    if hasattr(wp, "LOG_WARNING"):  # no per-module "load took" lines
        wp.config.log_level = wp.LOG_WARNING
    kernel_notice.install(device)  # one line when kernels compile, instead of silence
    if device != "cpu":
        wp.init()
        return
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def quiet_stdout(enabled: bool = True) -> Any:
    """A context that swallows stdout (rsl-rl prints its model summaries on construction)."""
    import contextlib
    import io

    return contextlib.redirect_stdout(io.StringIO()) if enabled else contextlib.nullcontext()
