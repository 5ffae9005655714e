"""The scene as a set of named entities: the robot and each object, reached as
``env.scene["box"]`` (``env.scene.robot``, ``env.scene.objects``), each built once from the
compiled model and knowing its own bodies, geoms, parts and whether it is free.

``SceneContacts`` gathers the robot's contacts with every object into the (body, part)
arrays the contact terms and labels use: rows the robot's contact bodies
(``RobotCfg.contact_bodies``), columns the parts of the objects in scene order. With one
object the columns are its part names (``seat``), with several they are qualified by
entity (``table/top``, ``box/surface``), as the labels of a clip of that scene are.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

import torch

from contactmimic.errors import ClipFormatError, ContactMimicError
from contactmimic.objects.parts import ObjectCfg, qualified_part_names
from contactmimic.sim.contact_reduction import GeomPairForceReducer
from contactmimic.sim.object_view import DistanceKind, ObjectView
from contactmimic.sim.robot import RobotCfg, RobotView
from contactmimic.sim.simulator import Simulator


class SceneContacts:
    """The robot's contacts with all objects of the scene as one (N, B, P) set of arrays,
    P the parts of every object in scene order (``qualified_part_names``)."""

    def __init__(self, objects: Sequence[ObjectView]) -> None:
        if not objects:
            raise ContactMimicError("a scene without objects has no object contacts")
        self.objects = tuple(objects)
        self.contact_bodies = objects[0].contact_bodies
        self.contact_body_ids = objects[0].contact_body_ids
        self.part_names = qualified_part_names([o.cfg for o in objects])
        self.entity_of_part = tuple(o.name for o in objects for _ in o.part_names)
        """The entity each column belongs to."""

    def _cat(self, values: list[torch.Tensor]) -> torch.Tensor:
        return values[0] if len(values) == 1 else torch.cat(values, dim=-1)

    def force(self) -> torch.Tensor:
        """(N, B, P) |F|(b, p), newtons (``ObjectView.force`` of each object)."""
        return self._cat([o.force() for o in self.objects])

    def in_contact(self, threshold: float = 1.0) -> torch.Tensor:
        """(N, B, P) c(b, p) = |F|(b, p) > threshold newtons."""
        return self.force() > threshold

    def impulse(self, dt: float) -> torch.Tensor:
        """(N, B, P) contact impulse of one step, |F| dt (N s)."""
        return self.force() * dt

    def distance(self, kind: DistanceKind = "origin") -> torch.Tensor:
        """(N, B, P) d(b, p) in metres (``ObjectView.distance`` of each object)."""
        return self._cat([o.distance(kind) for o in self.objects])

    def part_mask(self, entities: Sequence[str]) -> torch.Tensor:
        """(P,) bool: the columns of the parts of ``entities``."""
        dev = self.contact_body_ids.device
        return torch.tensor([e in entities for e in self.entity_of_part], device=dev)

    def check_label_axes(
        self, body_names: Sequence[str], part_names: Sequence[str], source: str
    ) -> None:
        """Raise one ``ClipFormatError`` line when labels of ``source`` (a clip) do not
        share these axes: the robot's contact bodies (rows) and the objects' parts."""
        entities = ", ".join(f"'{o.name}'" for o in self.objects)
        for axis, theirs, ours, owner in (
            ("contact bodies", tuple(body_names), self.contact_bodies,
             "the robot (RobotCfg.contact_bodies)"),
            ("object parts", tuple(part_names), self.part_names, f"the scene's {entities}"),
        ):
            if theirs != ours:
                raise ClipFormatError(
                    f"{source}: label {axis} {list(theirs)} do not match those of {owner} "
                    f"{list(ours)}; regenerate the clip (tools/make_clips.py) for this robot "
                    "and these objects")


class Scene:
    """The env's entities by name: ``scene.robot`` and ``scene["<object>"]``."""

    def __init__(
        self,
        sim: Simulator,
        forces: GeomPairForceReducer,
        robot: RobotCfg,
        objects: Mapping[str, ObjectCfg],
    ) -> None:
        self.robot = RobotView(sim, robot.joint_names, robot.root_body)
        self.objects: dict[str, ObjectView] = {
            name: ObjectView(sim, forces, obj, robot.contact_bodies, robot.contact_geoms)
            for name, obj in objects.items()
        }
        """The objects by name, in scene order."""
        self.contacts: SceneContacts | None = (
            SceneContacts(list(self.objects.values())) if self.objects else None)
        """The robot's contacts with all objects (None without objects)."""

    def __getitem__(self, name: str) -> ObjectView:
        try:
            return self.objects[name]
        except KeyError:
            names = ", ".join(self.objects) or "none"
            raise ContactMimicError(
                f"the scene has no object '{name}' (its objects: {names})") from None

    def __contains__(self, name: object) -> bool:
        return name in self.objects

    def __iter__(self) -> Iterator[str]:
        return iter(self.objects)

    def __len__(self) -> int:
        return len(self.objects)

    @property
    def free_objects(self) -> tuple[ObjectView, ...]:
        """The objects with a free joint (those that can be moved by contact)."""
        return tuple(o for o in self.objects.values() if not o.fixed)
