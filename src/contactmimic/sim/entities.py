"""The scene as a set of named entities: the robot and each object, reached as
``env.scene["box"]`` (``env.scene.robot``, ``env.scene.objects``), each built once from the
compiled model and knowing its own bodies, geoms, parts and whether it is free; and the
scene's contact sensors, ``env.scene.sensors["<name>"]`` (``SceneCfg.sensors``).

``SceneContacts`` gathers the robot's contacts with every object into the (body, part)
arrays the contact terms and labels use: rows the robot's contact bodies
(``RobotCfg.contact_bodies``), columns the parts of the objects in scene order. With one
object the columns are its part names (``seat``), with several they are qualified by
entity (``table/top``, ``box/surface``), as the labels of a clip of that scene are.

One contact reduction per step serves them all: its slots (``scene_contact_slots``) are
the sensors' pairs, then each object's (contact body, part) pairs, objects in scene order.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import mujoco
import torch

from contactmimic.errors import ClipFormatError, ContactMimicError
from contactmimic.objects.parts import qualified_part_names
from contactmimic.sim.contact_array import ContactArray
from contactmimic.sim.contact_reduction import ContactSlot, GeomPairForceReducer
from contactmimic.sim.contact_sensors import ContactSensor, ContactSensors, contact_sensor_slots
from contactmimic.sim.object_contacts import object_contact_slots
from contactmimic.sim.object_view import ObjectView
from contactmimic.sim.robot import RobotCfg, RobotView
from contactmimic.sim.scene import SceneCfg
from contactmimic.sim.simulator import Simulator


def scene_robot(cfg: SceneCfg) -> RobotCfg:
    """The scene's robot; one error line without one."""
    if cfg.robot is None:
        raise ContactMimicError(
            "the scene has no robot; set SceneCfg.robot (e.g. "
            "contactmimic.robots.g1.robot_cfg())")
    return cfg.robot


def scene_contact_slots(mjm: mujoco.MjModel, cfg: SceneCfg) -> list[ContactSlot]:
    """The contact reduction's slots of a scene of ``cfg``: the pairs of each sensor
    (``SceneCfg.sensors`` order), then one per (contact body, part) of each object,
    objects in scene order."""
    robot = scene_robot(cfg)
    slots: list[ContactSlot] = []
    for name, sensor in cfg.sensors.items():
        slots += contact_sensor_slots(mjm, name, sensor)
    for obj in cfg.objects.values():
        slots += object_contact_slots(mjm, obj, robot.contact_bodies, robot.contact_geoms)
    return slots


class SceneContacts(ContactArray):
    """The robot's contacts with all objects of the scene as one (N, B, P) set of arrays,
    P the parts of every object in scene order (``qualified_part_names``): the objects'
    reduction slots side by side in one index."""

    def __init__(self, objects: Sequence[ObjectView]) -> None:
        if not objects:
            raise ContactMimicError("a scene without objects has no object contacts")
        first = objects[0]
        slots = torch.cat([o.slot_index for o in objects], dim=1)
        distances = [d for o in objects for d in o._distances]
        super().__init__(first.forces, slots, first.contact_bodies, first.contact_body_ids,
                         distances)
        self.objects = tuple(objects)
        self.part_names = qualified_part_names([o.cfg for o in objects])
        self.entity_of_part = tuple(o.name for o in objects for _ in o.part_names)
        """The entity each column belongs to."""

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
    """The env's entities by name: ``scene.robot``, ``scene["<object>"]`` and the contact
    sensors ``scene.sensors["<sensor>"]``; ``forces`` is the reduction over
    ``scene_contact_slots(mjm, cfg)``."""

    def __init__(self, sim: Simulator, forces: GeomPairForceReducer, cfg: SceneCfg) -> None:
        robot = scene_robot(cfg)
        self.robot = RobotView(sim, robot.joint_names, robot.root_body)
        self.objects: dict[str, ObjectView] = {
            name: ObjectView(sim, forces, obj, robot.contact_bodies, robot.contact_geoms)
            for name, obj in cfg.objects.items()
        }
        """The objects by name, in scene order."""
        self.contacts: SceneContacts | None = (
            SceneContacts(list(self.objects.values())) if self.objects else None)
        """The robot's contacts with all objects (None without objects)."""
        self.sensors = ContactSensors(
            {name: ContactSensor(name, s, forces) for name, s in cfg.sensors.items()})
        """The contact sensors by name (``SceneCfg.sensors``)."""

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
