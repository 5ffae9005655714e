"""Contact sensors declared in the scene config (``SceneCfg.sensors``): a named set of
(robot body, other geom or body) pairs, each read as the net contact force between the
body's geoms and the other's, from the env's contact reduction (``contact_reduction.py``).
The env reaches them as ``env.scene.sensors["<name>"]``.

``contact_sensor_editor`` adds the equivalent MuJoCo contact sensors (found + net force) to
a spec, and ``contact_sensor_force`` reads them, for comparisons with the reduction
(``tools/bench_contact_sensing.py`` and the tests); the env's scene has no MuJoCo sensors.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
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
from contactmimic.sim.spec_editor import SpecEditor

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


@dataclass(frozen=True)
class ContactSensorCfg:
    """A contact sensor of the scene: the net contact force of each of its ``pairs``,
    reduced from the contact buffer once per step; pair names are unique in a sensor."""

    pairs: tuple[ContactPair, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.pairs]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ContactMimicError(
                f"contact sensor pairs {twice} are named more than once; give each pair "
                "of a sensor its own name")


def sensor_slot_name(sensor: str, pair: ContactPair) -> str:
    """The reduction slot of ``pair`` of sensor ``sensor``."""
    return f"{sensor}/{pair.name}"


def contact_sensor_slots(
    mjm: mujoco.MjModel, sensor: str, cfg: ContactSensorCfg
) -> list[ContactSlot]:
    """One reduction slot per pair of the sensor, in pair order: side A the geoms of
    ``body``, side B the ``other`` geom (or the geoms of body ``other``)."""
    slots = []
    for p in cfg.pairs:
        other = body_geoms(mjm, p.other) if p.other_is_body else geom_ids(mjm, [p.other])
        slots.append(ContactSlot(name=sensor_slot_name(sensor, p),
                                 side_a=body_geoms(mjm, p.body), side_b=other))
    return slots


class ContactSensor:
    """One contact sensor across worlds: the net force of each pair (the last physics
    step's contacts)."""

    def __init__(self, name: str, cfg: ContactSensorCfg, forces: GeomPairForceReducer) -> None:
        self.name = name
        self.cfg = cfg
        self.pair_names = tuple(p.name for p in cfg.pairs)
        self.bodies = tuple(p.body for p in cfg.pairs)
        """The robot body of each pair."""
        self.forces = forces
        self._slots = forces.slot_indices([sensor_slot_name(name, p) for p in cfg.pairs])

    def force(self) -> torch.Tensor:
        """(N, pairs, 3) net contact force the body exerts on the other, world frame (zero
        when not touching)."""
        return self.forces.latest_net_force[:, self._slots]

    def force_magnitude(self) -> torch.Tensor:
        """(N, pairs) |F| in newtons."""
        return self.force().norm(dim=-1)


class ContactSensors(Mapping[str, ContactSensor]):
    """The scene's contact sensors by name (``SceneCfg.sensors`` order)."""

    def __init__(self, sensors: Mapping[str, ContactSensor]) -> None:
        self._sensors = dict(sensors)

    def __getitem__(self, name: str) -> ContactSensor:
        try:
            return self._sensors[name]
        except KeyError:
            names = ", ".join(self._sensors) or "none"
            raise ContactMimicError(
                f"the scene has no contact sensor '{name}' (its sensors: {names}); declare "
                "it in SceneCfg.sensors") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._sensors)

    def __len__(self) -> int:
        return len(self._sensors)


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
