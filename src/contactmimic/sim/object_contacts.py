"""The (robot body, object part) contact slots of an object: which geoms the contact
reduction sums for each (b, p). The object entity (``sim/object_view.py::ObjectView``)
reads their forces.

Forces come from the env's contact reduction (``contact_reduction.py``): one slot per
(contact-capable body b, part p), side A the robot geoms of b (``RobotCfg.contact_geoms[b]``),
side B the part's geoms, so |F|(b, p) is the magnitude of the net force between b and p
(MuJoCo's netforce semantic: opposing contacts cancel).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco

from contactmimic.objects.mjcf import geom_name, part_geom_ids
from contactmimic.objects.parts import ObjectCfg
from contactmimic.sim.contact_reduction import ContactSlot, geom_ids
from contactmimic.sim.contact_sensors import ContactPair


def object_slot_name(obj: ObjectCfg, body: str, part: str) -> str:
    return f"{obj.name}/{body}/{part}"


def object_contact_slots(
    mjm: mujoco.MjModel,
    obj: ObjectCfg,
    contact_bodies: Sequence[str],
    body_geoms: Mapping[str, Sequence[str]],
) -> list[ContactSlot]:
    """One reduction slot per (contact-capable body, part), bodies major."""
    parts = part_geom_ids(mjm, obj)
    return [
        ContactSlot(
            name=object_slot_name(obj, b, part),
            side_a=geom_ids(mjm, body_geoms[b]),
            side_b=parts[part],
        )
        for b in contact_bodies
        for part in obj.part_names
    ]


def object_contact_pairs(
    robot: mujoco.MjModel,
    obj: ObjectCfg,
    contact_bodies: Sequence[str],
    body_geoms: Mapping[str, Sequence[str]],
) -> tuple[ContactPair, ...]:
    """MuJoCo contact sensors that together measure the object's slots: one per (robot
    body owning a geom of b, geom of part p); ``robot`` is a model holding the robot (for
    the geoms' owners). Only for comparisons with the reduction (``contact_sensor_editor``;
    the env's scene has no MuJoCo sensors)."""

    def owner_of(geom: str) -> str:
        return robot.body(int(robot.geom_bodyid[robot.geom(geom).id])).name

    pairs = []
    for b in contact_bodies:
        owners = sorted({owner_of(g) for g in body_geoms[b]})
        for owner in owners:
            for part, geoms in obj.parts.items():
                for i in range(len(geoms)):
                    pairs.append(
                        ContactPair(
                            name=f"{obj.name}/{b}/{owner}/{part}/{i}",
                            body=owner,
                            other=geom_name(obj, part, i),
                        )
                    )
    return tuple(pairs)
