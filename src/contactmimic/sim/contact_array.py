"""The robot's contacts with a set of object parts as (N, B, P) arrays: rows the robot's
contact bodies (``RobotCfg.contact_bodies``), columns the parts. One object's entity
(``sim/object_view.py::ObjectView``) and the whole scene's contacts
(``sim/entities.py::SceneContacts``, the objects' columns side by side) are both one.

|F|(b, p) is read from the env's contact reduction (``contact_reduction.py``) through one
(B, P) index of reduction slots: one gather and a norm per read, whatever the number of
objects. d(b, p) is each object's own (``ObjectView``: its part geometry and pose), the
columns of several objects joined.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal

import torch

from contactmimic.sim.contact_reduction import GeomPairForceReducer

DistanceKind = Literal["origin", "geometry"]
DISTANCE_KINDS: tuple[str, ...] = ("origin", "geometry")

DistanceFn = Callable[[DistanceKind], torch.Tensor]
"""d(b, p) of one object's parts: (N, B, P_object) metres."""


class ContactArray:
    """Contact force, contact state, impulse and distance of (contact body, part) pairs."""

    def __init__(
        self,
        forces: GeomPairForceReducer,
        slot_index: torch.Tensor,
        contact_bodies: Sequence[str],
        contact_body_ids: torch.Tensor,
        distances: Sequence[DistanceFn],
    ) -> None:
        self.forces = forces
        self.slot_index = slot_index
        """(B, P) the reduction slot of each (contact body, part)."""
        self._flat_slots = slot_index.reshape(-1)
        self.contact_bodies = tuple(contact_bodies)
        self.contact_body_ids = contact_body_ids
        """(B,) model body ids of the contact bodies (rows of the contact arrays)."""
        self._distances = tuple(distances)

    def force(self) -> torch.Tensor:
        """(N, B, P) magnitude (N) of the net contact force between body b and part p."""
        f = self.forces.latest_net_force[:, self._flat_slots].norm(dim=-1)
        return f.view(-1, *self.slot_index.shape)

    def in_contact(self, threshold: float = 1.0) -> torch.Tensor:
        """(N, B, P) c(b, p) = |F|(b, p) > threshold newtons."""
        return self.force() > threshold

    def impulse(self, dt: float) -> torch.Tensor:
        """(N, B, P) contact impulse of one step, |F| dt (N s)."""
        return self.force() * dt

    def distance(self, kind: DistanceKind = "origin") -> torch.Tensor:
        """(N, B, P) d(b, p) in metres, 0 where b is on or inside part p; current as of the
        last kinematics pass. ``origin``: from the origin of body b to the surface of part
        p (the paper's); ``geometry``: the gap between b's collision geoms and p's
        primitives (the first call starts its kernel, which then runs after every
        kinematics pass)."""
        values = [d(kind) for d in self._distances]
        return values[0] if len(values) == 1 else torch.cat(values, dim=-1)
