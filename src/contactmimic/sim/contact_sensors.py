"""Per-pair contact force sensing with MuJoCo contact sensors (run on device by
mujoco-warp): one sensor per (robot body, other geom or body) pair reports whether the
pair touches and the net contact force between them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.sim.scene import SpecEditor

_DATASPEC = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | (
    1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE)
)
_REDUCE_NETFORCE = 3
_VALUES_PER_SENSOR = 4  # found + force xyz


@dataclass(frozen=True)
class ContactPair:
    """Net contact between the geoms of robot body ``body`` and ``other`` (a geom name, or
    a body name when ``other_is_body``)."""

    name: str
    body: str
    other: str
    other_is_body: bool = False


def contact_sensor_editor(pairs: Sequence[ContactPair]) -> SpecEditor:
    """A scene editor adding one contact sensor per pair."""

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


class ContactSensorView:
    """Batched net contact forces of a set of pairs, read from ``sensordata`` on device."""

    def __init__(
        self, mjm: mujoco.MjModel, sensordata: torch.Tensor, pairs: Sequence[ContactPair]
    ) -> None:
        self.sensordata = sensordata
        self.names = tuple(p.name for p in pairs)
        adrs = []
        for p in pairs:
            sid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SENSOR, f"contact/{p.name}")
            if sid < 0:
                raise ContactMimicError(f"contact sensor '{p.name}' is not in the scene")
            adrs.append(int(mjm.sensor_adr[sid]))
        base = torch.tensor(adrs, dtype=torch.long, device=sensordata.device)
        self._force_idx = base[:, None] + torch.arange(1, 4, device=sensordata.device)

    def force(self) -> torch.Tensor:
        """(N, pairs, 3) net contact force of each pair (zero when not touching)."""
        return self.sensordata[:, self._force_idx]

    def force_magnitude(self) -> torch.Tensor:
        """(N, pairs) |F| in newtons."""
        return self.force().norm(dim=-1)
