"""Per-pair contact forces: the net contact force between the geoms of a robot body and
another geom (or body), read from the env's contact reduction (``contact_reduction.py``).

The scene carries no contact sensors. ``contact_sensor_editor`` still adds the equivalent
MuJoCo contact sensors (found + net force) to a spec, and ``contact_sensor_force`` reads
them, for comparisons with the reduction (``tools/bench_contact_sensing.py`` and the tests).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.sim.contact_reduction import (
    ContactSlot,
    GeomPairForceReducer,
    body_geoms,
    geom_ids,
)
from contactmimic.sim.scene import SpecEditor

_DATASPEC = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | (
    1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE)
)
_REDUCE_NETFORCE = 3


@dataclass(frozen=True)
class ContactPair:
    """Net contact between the geoms of robot body ``body`` and ``other`` (a geom name, or
    a body name when ``other_is_body``)."""

    name: str
    body: str
    other: str
    other_is_body: bool = False


def contact_pair_slots(mjm: mujoco.MjModel, pairs: Sequence[ContactPair]) -> list[ContactSlot]:
    """One reduction slot per pair, named like the pair: side A the geoms of ``body``,
    side B the ``other`` geom (or the geoms of body ``other``)."""
    slots = []
    for p in pairs:
        other = body_geoms(mjm, p.other) if p.other_is_body else geom_ids(mjm, [p.other])
        slots.append(ContactSlot(name=p.name, side_a=body_geoms(mjm, p.body), side_b=other))
    return slots


class ContactSensorView:
    """Batched net contact forces of a set of pairs (the last physics step's contacts)."""

    def __init__(self, forces: GeomPairForceReducer, pairs: Sequence[ContactPair]) -> None:
        self.forces = forces
        self.names = tuple(p.name for p in pairs)
        self._slots = forces.slot_indices(self.names)

    def force(self) -> torch.Tensor:
        """(N, pairs, 3) net contact force the body exerts on the other, world frame (zero
        when not touching)."""
        return self.forces.latest_net_force[:, self._slots]

    def force_magnitude(self) -> torch.Tensor:
        """(N, pairs) |F| in newtons."""
        return self.force().norm(dim=-1)


# --------------------------------------------------------------- MuJoCo contact sensors
def contact_sensor_editor(pairs: Sequence[ContactPair]) -> SpecEditor:
    """A scene editor adding one MuJoCo contact sensor (found + net force) per pair."""

    def edit(spec: mujoco.MjSpec) -> None:
        for p in pairs:
            spec.add_sensor(
                name=f"contact/{p.name}",
                type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                objname=p.body,
                reftype=mujoco.mjtObj.mjOBJ_BODY if p.other_is_body else mujoco.mjtObj.mjOBJ_GEOM,
                refname=p.other,
                intprm=[_DATASPEC, _REDUCE_NETFORCE, 1],
            )

    return edit


def contact_sensor_force(
    mjm: mujoco.MjModel, sensordata: torch.Tensor, pairs: Sequence[ContactPair]
) -> torch.Tensor:
    """(N, pairs, 3) net force of the pairs' contact sensors (``contact_sensor_editor``)."""
    adrs = []
    for p in pairs:
        sid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SENSOR, f"contact/{p.name}")
        if sid < 0:
            raise ContactMimicError(f"contact sensor '{p.name}' is not in the scene")
        adrs.append(int(mjm.sensor_adr[sid]))
    base = torch.tensor(adrs, dtype=torch.long, device=sensordata.device)
    return sensordata[:, base[:, None] + torch.arange(1, 4, device=sensordata.device)]
