"""The robot's contacts as a world of a motion set sees them: the (body, part) columns of
the objects of the motion it follows, gathered per world from the scene's columns of all
entities (``sim/entities.py::SceneContacts``), so contact sensing, labels and distances
follow the world's motion and a parked entity of another motion never counts.

Columns a motion lacks (the set's widest motion has more parts) read no force and a
distance of ``FAR_M``: a pair that never touches, as a parked object's would."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from contactmimic.errors import ClipFormatError
from contactmimic.sim.entities import SceneContacts
from contactmimic.sim.object_view import DistanceKind

FAR_M = 100.0
"""The distance (m) of a padding column."""


class MotionContacts(SceneContacts):
    """``SceneContacts``'s interface over per-world columns: ``columns`` (N, S) holds the
    scene column of each of a world's S label columns (the padding column where -1)."""

    def __init__(self, scene: SceneContacts, columns: torch.Tensor,
                 part_names: Sequence[str]) -> None:
        # a view of ``scene``: its state is the scene's, nothing to build
        self.scene = scene
        self.entity_of_part = scene.entity_of_part
        self.objects = scene.objects
        self.contact_bodies = scene.contact_bodies
        self.contact_body_ids = scene.contact_body_ids
        self.part_names = tuple(part_names)
        """The label columns of the set's first motion (the others are positional)."""
        self.columns = columns
        """(N, S) per world: the scene column of each label column (written at reset)."""
        self._pad = len(scene.part_names)

    def _gather(self, full: torch.Tensor, pad_value: float) -> torch.Tensor:
        """(N, B, S) of a (N, B, P) scene array: each world's columns."""
        pad = torch.full_like(full[..., :1], pad_value)
        cols = torch.where(self.columns < 0, self._pad, self.columns)
        index = cols[:, None, :].expand(-1, full.shape[1], -1)
        return torch.cat((full, pad), dim=-1).gather(-1, index)

    def force(self) -> torch.Tensor:
        """(N, B, S) |F|(b, p) of each world's motion's parts, newtons."""
        return self._gather(self.scene.force(), 0.0)

    def in_contact(self, threshold: float = 1.0) -> torch.Tensor:
        return self.force() > threshold

    def impulse(self, dt: float) -> torch.Tensor:
        return self.force() * dt

    def distance(self, kind: DistanceKind = "origin") -> torch.Tensor:
        """(N, B, S) d(b, p) in metres of each world's motion's parts."""
        return self._gather(self.scene.distance(kind), FAR_M)

    def check_label_axes(self, body_names: Sequence[str], part_names: Sequence[str],
                         source: str) -> None:
        if tuple(body_names) != self.contact_bodies:
            raise ClipFormatError(
                f"{source}: label contact bodies {list(body_names)} do not match those of the "
                f"robot {list(self.contact_bodies)}; regenerate the clip (tools/make_clips.py) "
                "for this robot")
