"""Command-line parsing with checked values: every count-like option names its accepted
range, and every parse error is one ``error:`` line (no usage block, no traceback), before
anything is built or written."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any, NoReturn


class Parser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line: ``error: <prog>: <what>
    (see <prog> --help)``, exit code 2. Options are matched whole (no prefixes: a typo
    such as ``--num-env`` is an error, not silently ``--num-envs``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # Any: argparse's own arguments
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        print(f"error: {self.prog}: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def count(minimum: int = 1, maximum: int | None = None) -> Callable[[str], int]:
    """An ``argparse`` type: an integer in [minimum, maximum] (no upper bound if None)."""
    span = f"from {minimum} to {maximum}" if maximum is not None else f"{minimum} or more"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"'{text}' is not a whole number; give one {span}") from None
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"{value} is out of range; give a number {span}")
        return value

    parse.__name__ = "count"
    return parse


def positive_float(text: str) -> float:
    """An ``argparse`` type: a number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{value} must be greater than 0")
    return value


PORT = count(1, 65535)
"""A TCP port."""
SEED = count(0, 2**32 - 1)
"""A random seed (numpy's range)."""


def summary(doc: str | None) -> str:
    """A module docstring's first paragraph on one line: a ``--help`` description that is
    never cut mid-sentence (its first line alone often is)."""
    first = (doc or "").strip().split("\n\n", 1)[0]
    return " ".join(first.split())


def add_physics_options(p: argparse.ArgumentParser) -> None:
    """``--physics`` and ``--threads`` (``SimCfg.physics`` / ``SimCfg.threads``)."""
    from contactmimic.sim.physics_choice import PHYSICS_ENGINES

    p.add_argument("--physics", choices=PHYSICS_ENGINES, default=None,
                   help="who runs the physics: mujoco (MuJoCo's C library, CPU only, the "
                   "CPU default) or mujoco-warp (any device, the CUDA default)")
    p.add_argument("--threads", type=count(), default=None,
                   help="threads stepping the worlds with --physics mujoco (default: the "
                   "cores this process may use)")


def check_physics_option(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--physics mujoco`` with a ``--device`` other than the CPU: one error line, before
    anything starts (without ``--device`` the tools check the device they resolve)."""
    device = getattr(args, "device", None)
    if getattr(args, "physics", None) == "mujoco" and device and not device.startswith("cpu"):
        p.error(f"--physics mujoco runs on the CPU, not on {device}; choose from mujoco (with "
                "--device cpu) or mujoco-warp (any device)")
