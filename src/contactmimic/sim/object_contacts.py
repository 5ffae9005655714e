"""(robot body, object part) contact forces and distances, batched on device.

Forces come from MuJoCo contact sensors (found + net force) between each robot geom owner
of a contact-capable body and each geom of a part; a fixed reduction sums them into
|F|(b, p). Distances d(b, p) from a body's origin to a part's surface are analytic
(``objects.distance``). Nothing here leaves the device.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import torch

from contactmimic.objects.distance import build_part_geometry
from contactmimic.objects.mjcf import geom_name
from contactmimic.objects.parts import ObjectCfg
from contactmimic.robots.g1 import constants as g1
from contactmimic.sim.contact_sensors import ContactPair, ContactSensorView
from contactmimic.sim.scene import robot_model


def _geom_owner(geom: str) -> str:
    m = robot_model()
    return m.body(int(m.geom_bodyid[m.geom(geom).id])).name


def object_contact_pairs(
    obj: ObjectCfg,
    contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
    body_geoms: Mapping[str, Sequence[str]] = g1.CONTACT_GEOMS,
) -> tuple[ContactPair, ...]:
    """One contact sensor per (robot body owning a geom of b, geom of part p)."""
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
        mjm: mujoco.MjModel,
        sensordata: torch.Tensor,
        obj: ObjectCfg,
        contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
        body_geoms: Mapping[str, Sequence[str]] = g1.CONTACT_GEOMS,
    ) -> None:
        pairs = object_contact_pairs(obj, contact_bodies, body_geoms)
        self.sensors = ContactSensorView(mjm, sensordata, pairs)
        self.bodies = tuple(contact_bodies)
        self.parts = obj.part_names
        dev = sensordata.device
        nb, npart = len(self.bodies), len(self.parts)
        reduce = torch.zeros(nb * npart, len(pairs), device=dev)
        for s, p in enumerate(pairs):
            _, b, _, part, _ = p.name.split("/")
            reduce[self.bodies.index(b) * npart + self.parts.index(part), s] = 1.0
        self._reduce = reduce.T.contiguous()
        self.geometry = build_part_geometry(obj, device=dev)
        self.body_ids = torch.tensor([mjm.body(b).id for b in self.bodies], device=dev)

    def force(self) -> torch.Tensor:
        """(N, B, P) contact force magnitude (N): sum over the pair's geoms of |net force|."""
        f = self.sensors.force_magnitude() @ self._reduce
        return f.view(-1, len(self.bodies), len(self.parts))

    def in_contact(self, threshold: float = 1.0) -> torch.Tensor:
        return self.force() > threshold

    def distance(
        self, xpos: torch.Tensor, obj_pos: torch.Tensor, obj_quat: torch.Tensor
    ) -> torch.Tensor:
        """(N, B, P) distance (m) from each body origin to each part surface (signed)."""
        pts = xpos[:, self.body_ids]
        return self.geometry.distance(pts, obj_pos[:, None], obj_quat[:, None])

    def impulse(self, dt: float) -> torch.Tensor:
        """(N, B, P) contact impulse of one step, |F| dt (N s)."""
        return self.force() * dt
