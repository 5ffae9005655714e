"""The motion command's reset noise ranges: per axis of the root pose or velocity (x, y, z,
roll, pitch, yaw), a (low, high) interval; axes not given are 0."""

from __future__ import annotations

import torch

from contactmimic.errors import ContactMimicError

AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def range_tensors(
    ranges: dict[str, tuple[float, float]], dev: torch.device | str
) -> tuple[torch.Tensor, torch.Tensor]:
    """The (6,) lows and highs of ``ranges`` in ``AXES`` order."""
    lo = torch.tensor([ranges.get(k, (0.0, 0.0))[0] for k in AXES], device=dev)
    hi = torch.tensor([ranges.get(k, (0.0, 0.0))[1] for k in AXES], device=dev)
    return lo, hi


def check_ranges(name: str, ranges: dict[str, tuple[float, float]]) -> None:
    """One error line for an unknown axis or a reversed interval of ``MotionCommandCfg.name``."""
    unknown = [k for k in ranges if k not in AXES]
    if unknown:
        raise ContactMimicError(
            f"MotionCommandCfg.{name} has axis {unknown[0]!r}; use {', '.join(AXES)}")
    for axis, (lo, hi) in ranges.items():
        if lo > hi:
            raise ContactMimicError(
                f"MotionCommandCfg.{name}[{axis!r}] is ({lo}, {hi}); give (low, high)")
