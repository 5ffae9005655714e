"""Target contact pairs of a contact clip: ``"body:part,..."`` strings, and the default
pairs read from a clip's labels. The target is a set of robot bodies and a set of object
parts (the command treats every body x part of the two sets as a target pair)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from contactmimic.errors import ContactMimicError

MIN_TARGET_FRACTION = 0.05
"""A (body, part) pair is a default target when it is labelled in at least 5% of frames."""


def _body(name: str, bodies: Sequence[str], where: str) -> str:
    for cand in (name, f"{name}_link"):
        if cand in bodies:
            return cand
    raise ContactMimicError(
        f"{where}: {name!r} is not a contact body; use one of "
        f"{[b.removesuffix('_link') for b in bodies]}"
    )


def parse_target_pairs(
    text: str, bodies: Sequence[str], parts: Sequence[str], where: str = "--target"
) -> tuple[list[str], list[str]]:
    """``"right_wrist_yaw:top,left_wrist_yaw:top"`` -> (target bodies, target parts), both in
    first-mention order; bodies may leave out the ``_link`` suffix."""
    out_b: list[str] = []
    out_p: list[str] = []
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise ContactMimicError(f"{where} {text!r} names no pair; write body:part[,body:part]")
    for item in items:
        body, sep, part = item.partition(":")
        if not sep or not body or not part:
            example = parts[0] if parts else "seat"
            raise ContactMimicError(
                f"{where}: {item!r} is not body:part (e.g. right_wrist_yaw:{example})"
            )
        b = _body(body.strip(), bodies, where)
        p = part.strip()
        if p not in parts:
            raise ContactMimicError(f"{where}: the object has no part {p!r}; parts: {list(parts)}")
        if b not in out_b:
            out_b.append(b)
        if p not in out_p:
            out_p.append(p)
    return out_b, out_p


def default_target_pairs(
    labels: np.ndarray,
    bodies: Sequence[str],
    parts: Sequence[str],
    min_fraction: float = MIN_TARGET_FRACTION,
) -> tuple[list[str], list[str]]:
    """The bodies and parts of every pair labelled in >= ``min_fraction`` of the frames
    (labels (T, nB, nP)); empty lists when nothing is touched that often."""
    frac = np.asarray(labels, dtype=np.float64).mean(axis=0)  # (nB, nP)
    b_idx, p_idx = np.nonzero(frac >= min_fraction)
    return (
        [bodies[i] for i in sorted(set(b_idx.tolist()))],
        [parts[i] for i in sorted(set(p_idx.tolist()))],
    )


def format_target_pairs(bodies: Sequence[str], parts: Sequence[str]) -> str:
    """The ``--target`` string of a target (every body with every part)."""
    return ",".join(f"{b.removesuffix('_link')}:{p}" for b in bodies for p in parts)
