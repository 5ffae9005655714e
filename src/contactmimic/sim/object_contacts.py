"""(robot body, object part) contact forces and distances, batched on device.

Forces come from the env's contact reduction (``contact_reduction.py``): one slot per
(contact-capable body b, part p), side A the robot geoms of b (``g1.CONTACT_GEOMS[b]``),
side B the part's geoms, so |F|(b, p) is the magnitude of the net force between b and p
(MuJoCo's netforce semantic: opposing contacts cancel). Distances d(b, p) are the gaps
between b's collision geoms and p's primitives (``sim/body_part_distance.py``), computed
after every kinematics pass. Nothing here leaves the device.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import torch

from contactmimic.objects.mjcf import geom_name, part_geom_ids
from contactmimic.objects.parts import ObjectCfg
from contactmimic.robots.g1 import constants as g1
from contactmimic.sim.body_part_distance import BodyPartDistance
from contactmimic.sim.contact_reduction import ContactSlot, GeomPairForceReducer, geom_ids
from contactmimic.sim.contact_sensors import ContactPair
from contactmimic.sim.scene import robot_model
from contactmimic.sim.simulator import Simulator


def object_slot_name(obj: ObjectCfg, body: str, part: str) -> str:
    return f"{obj.name}/{body}/{part}"


def object_contact_slots(
    mjm: mujoco.MjModel,
    obj: ObjectCfg,
    contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
    body_geoms: Mapping[str, Sequence[str]] = g1.CONTACT_GEOMS,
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


def _geom_owner(geom: str) -> str:
    m = robot_model()
    return m.body(int(m.geom_bodyid[m.geom(geom).id])).name


def object_contact_pairs(
    obj: ObjectCfg,
    contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
    body_geoms: Mapping[str, Sequence[str]] = g1.CONTACT_GEOMS,
) -> tuple[ContactPair, ...]:
    """The MuJoCo contact sensors the object's contacts used to be read from: one per
    (robot body owning a geom of b, geom of part p). Only for comparisons with the
    reduction (``contact_sensor_editor``; the env's scene has no contact sensors)."""
    pairs = []
    for b in contact_bodies:
        owners = sorted({_geom_owner(g) for g in body_geoms[b]})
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


class ObjectContactView:
    """|F|(b, p), contact c(b, p) = |F| > threshold, and d(b, p) for one object."""

    def __init__(
        self,
        sim: Simulator,
        forces: GeomPairForceReducer,
        obj: ObjectCfg,
        contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
        body_geoms: Mapping[str, Sequence[str]] = g1.CONTACT_GEOMS,
    ) -> None:
        self.forces = forces
        self.bodies = tuple(contact_bodies)
        self.parts = obj.part_names
        dev = forces.latest_net_force.device
        names = [object_slot_name(obj, b, p) for b in self.bodies for p in self.parts]
        self._slots = forces.slot_indices(names)
        self.body_ids = torch.tensor([sim.mj_model.body(b).id for b in self.bodies], device=dev)
        self._distance = BodyPartDistance(sim, obj, self.bodies, body_geoms)
        sim.add_kinematics_hook(self._distance.compute)

    def force(self) -> torch.Tensor:
        """(N, B, P) magnitude (N) of the net contact force between body b and part p."""
        f = self.forces.latest_net_force[:, self._slots].norm(dim=-1)
        return f.view(-1, len(self.bodies), len(self.parts))

    def in_contact(self, threshold: float = 1.0) -> torch.Tensor:
        return self.force() > threshold

    def distance(self) -> torch.Tensor:
        """(N, B, P) gap (m) between the collision geoms of body b and the primitives of
        part p, 0 where they overlap; current as of the last kinematics pass."""
        return self._distance.value

    def impulse(self, dt: float) -> torch.Tensor:
        """(N, B, P) contact impulse of one step, |F| dt (N s)."""
        return self.force() * dt
