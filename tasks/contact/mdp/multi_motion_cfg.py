"""Settings of the multi-motion command (``mdp/multi_motion_command.py``): the motions of
the set, how a world draws its motion at reset, and the label mixing groups."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from contactmimic.errors import ContactMimicError
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommandCfg

MotionSampling = Literal["uniform", "adaptive"]


@dataclass(frozen=True)
class MotionEntry:
    """One motion of a set: its clip, its far variants and its target pairs."""

    name: str
    clip_path: str
    far_clip_paths: tuple[str, ...] = ()
    target_bodies: tuple[str, ...] | None = None
    """None: the clip's ``metadata["target_bodies"]``."""
    target_parts: tuple[str, ...] | None = None


def parse_mix_groups(groups: Sequence[str], names: Sequence[str]) -> list[tuple[int, int]]:
    """``"A:B"`` groups as pairs of motion indices; one error line for a bad group."""
    pairs: list[tuple[int, int]] = []
    seen: set[str] = set()
    for group in groups:
        parts = group.split(":")
        if len(parts) != 2 or parts[0] == parts[1]:
            raise ContactMimicError(
                f"mix_contact_groups entry {group!r}: give two motions as 'A:B'")
        for p in parts:
            if p not in names:
                raise ContactMimicError(
                    f"mix_contact_groups entry {group!r}: no motion {p!r} (motions: "
                    f"{', '.join(names)})")
            if p in seen:
                raise ContactMimicError(
                    f"mix_contact_groups: motion {p!r} is in two groups; give each once")
            seen.add(p)
        pairs.append((list(names).index(parts[0]), list(names).index(parts[1])))
    return pairs


@dataclass(kw_only=True)
class MultiMotionSettings(ContactMotionCommandCfg):
    """The contact command's settings (noise, sampling bins, augmentation probabilities,
    applied to every motion) over a set of motions (``MultiMotionCommandCfg``)."""

    motions: tuple[MotionEntry, ...] = ()
    motion_sampling: MotionSampling = "uniform"
    """How a reset world draws its motion: ``uniform``, or ``adaptive`` (weighted by each
    motion's recent failure rate, like the bins)."""
    motion_adaptive_alpha: float = 0.01
    """``adaptive``: the weight of a reset's failures in each motion's failure rate."""
    motion_uniform_ratio: float = 0.5
    """``adaptive``: the uniform share mixed into the motion weights."""
    mix_contact_groups: tuple[str, ...] = ()
    """Motions whose labels are swapped per episode (``"A:B"``: an A episode may get B's
    labels, and the other way round), as the authors' release does."""
    mix_contact_prob: float = 0.0
    """Probability of a swapped-label episode for a motion in a group."""

    def validate(self) -> None:
        super().validate()
        if len(self.motions) < 1:
            raise ContactMimicError("MultiMotionSettings.motions is empty; give the motions")
        names = [m.name for m in self.motions]
        if len(set(names)) != len(names):
            raise ContactMimicError(
                f"MultiMotionSettings.motions names {names}: give each motion once")
        if self.motion_sampling not in ("uniform", "adaptive"):
            raise ContactMimicError(
                f"motion_sampling {self.motion_sampling!r}: use uniform or adaptive")
        for name in ("mix_contact_prob", "motion_adaptive_alpha"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ContactMimicError(
                    f"MultiMotionSettings.{name} is {p}; a probability is in [0, 1]")
        parse_mix_groups(self.mix_contact_groups, names)
