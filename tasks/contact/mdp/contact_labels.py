"""The contact labels a contact command gives the policy: the task pairs of a clip, the
labels of a world's episode (its augmentations and the test-time override applied) and the
far variant evaluation follows."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.motion.far_variants import EVAL_INFLATION_M


def task_mask_of(body_names: Sequence[str], part_names: Sequence[str], bodies: Sequence[str],
                 parts: Sequence[str], device: torch.device | str) -> torch.Tensor:
    """(B, P) 1 on the task pairs ``bodies`` x ``parts`` of the label axes."""
    mask = torch.zeros(len(body_names), len(part_names), device=device)
    for b in bodies:
        for p in parts:
            mask[list(body_names).index(b), list(part_names).index(p)] = 1.0
    return mask


def eval_far_variant(inflations_m: Sequence[float]) -> int:
    """Of a motion's far variants (their inflations, m), the one evaluation and the viewer
    follow: the ``EVAL_INFLATION_M`` one when present, else the middle one."""
    for k, d in enumerate(inflations_m):
        if abs(d - EVAL_INFLATION_M) < 1e-6:
            return k
    return len(inflations_m) // 2


def commanded_labels(labels: torch.Tensor, task_labels: torch.Tensor, task_mask: torch.Tensor,
                     task_on: torch.Tensor, removed: torch.Tensor,
                     override: torch.Tensor) -> torch.Tensor:
    """(N, B, P) the labels a world is given: ``labels`` (N, B, P) off the task pairs,
    ``task_labels`` (N, B, P) on them where ``task_on`` (N,) (near keypoints xor the flip),
    0 where ``removed`` (N, 1 or B, P) is 1 (the parked objects' columns), and where the
    ``override`` (N, B) is 0 or 1 the task pairs forced to it. ``task_mask``: (B, P), or
    (N, B, P) a world's own."""
    out = labels * (1.0 - task_mask) + task_labels * task_mask * task_on[:, None, None].float()
    out = out * (1.0 - removed)
    keep = override < 0  # (N, B)
    forced = override.clamp(min=0.0)[:, :, None] * task_mask
    return torch.where(keep[:, :, None], out, forced)


def override_indices(body_names: Sequence[str], bodies: Sequence[str] | None) -> list[int]:
    """The label rows of ``bodies`` (None: all of ``body_names``); one error line for a
    body that is not a contact body."""
    chosen = list(bodies or body_names)
    unknown = [b for b in chosen if b not in body_names]
    if unknown:
        raise ContactMimicError(
            f"unknown contact bodies {unknown}; choose from {', '.join(body_names)}")
    return [list(body_names).index(b) for b in chosen]
