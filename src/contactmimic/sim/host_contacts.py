"""The contacts of many ``MjData`` as one mujoco-warp contact buffer, vectorised.

After the substeps every world's ``MjData`` holds the contacts of its last substep and the
constraint forces of that substep's solve. ``gather`` collects them (a handful of array
views per world, no per-contact Python), ``write`` lays them out as mujoco-warp's contact
buffer (geom pair, world id, count: what the torch reducers read) and decodes every
contact's force at once, with what ``mj_contactForce`` does per contact: the pyramidal cone
decoded (normal = sum of the pyramid's edges, tangent i = (edge 2i - edge 2i+1) * mu_i), or
the elliptic cone's rows as they are, then rotated into the world frame by the contact frame
(rows: normal, tangent, tangent). That is mujoco-warp's ``contact_force(..., to_world_frame=
True)`` convention: the force on ``geom[1]`` from ``geom[0]``.

Contacts that produce no constraint row (``efc_address < 0``, e.g. excluded by a gap) keep a
zero force, as ``mj_contactForce`` gives them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import torch

from contactmimic.errors import SimulationBufferOverflowError
from contactmimic.sim.host_buffers import HostBuffers


@dataclass
class ContactLists:
    """The contacts of some worlds, as the arrays their ``MjData`` hold (one entry per world
    with contacts)."""

    world: list[int] = field(default_factory=list)
    count: list[int] = field(default_factory=list)
    geom: list[np.ndarray] = field(default_factory=list)
    frame: list[np.ndarray] = field(default_factory=list)
    efc_address: list[np.ndarray] = field(default_factory=list)
    dim: list[np.ndarray] = field(default_factory=list)
    friction: list[np.ndarray] = field(default_factory=list)
    efc_force: list[np.ndarray] = field(default_factory=list)

    def add(self, world: int, data: mujoco.MjData, forces: bool) -> None:
        """World ``world``'s contacts (views into ``data``: read before its next step)."""
        n = int(data.ncon)
        if n == 0:
            return
        c = data.contact
        self.world.append(world)
        self.count.append(n)
        self.geom.append(c.geom)
        if forces:
            self.frame.append(c.frame)
            self.efc_address.append(c.efc_address)
            self.dim.append(c.dim)
            self.friction.append(c.friction)
            self.efc_force.append(data.efc_force)

    def extend(self, other: ContactLists) -> None:
        for name in ("world", "count", "geom", "frame", "efc_address", "dim", "friction",
                     "efc_force"):
            getattr(self, name).extend(getattr(other, name))


def contact_forces_world(lists: ContactLists, pyramidal: bool) -> np.ndarray:
    """(total contacts, 6) world-frame force and torque of every contact in ``lists``."""
    efc = np.concatenate(lists.efc_force)
    base = np.cumsum([0] + [len(f) for f in lists.efc_force[:-1]])  # each world's first row
    counts = np.asarray(lists.count)
    address = np.concatenate(lists.efc_address)
    live = address >= 0
    row = np.where(live, address + np.repeat(base, counts), 0)
    dim = np.concatenate(lists.dim)
    mu = np.concatenate(lists.friction)
    n = len(row)
    local = np.zeros((n, 6))
    if pyramidal:
        edges = 2 * (dim - 1)  # pyramid edges of a contact (0 when frictionless)
        k = np.arange(max(int(edges.max()), 1))
        taken = k[None, :] < edges[:, None]
        pyramid = np.where(taken, efc[np.minimum(row[:, None] + k, len(efc) - 1)], 0.0)
        local[:, 0] = np.where(dim == 1, efc[row], pyramid.sum(1))
        for i in range(min(5, len(k) // 2)):
            tangent = (pyramid[:, 2 * i] - pyramid[:, 2 * i + 1]) * mu[:, i]
            local[:, i + 1] = np.where(i < dim - 1, tangent, 0.0)
    else:
        k = np.arange(int(dim.max()))
        taken = k[None, :] < dim[:, None]
        local[:, : len(k)] = np.where(
            taken, efc[np.minimum(row[:, None] + k, len(efc) - 1)], 0.0)
    local[~live] = 0.0
    frame = np.concatenate(lists.frame).reshape(n, 3, 3)  # rows: normal, tangent, tangent
    out = np.empty((n, 6))
    out[:, :3] = np.einsum("nij,ni->nj", frame, local[:, :3])
    out[:, 3:] = np.einsum("nij,ni->nj", frame, local[:, 3:])
    return out


def check_capacity(sim: HostBuffers, total: int) -> None:
    """One error line when ``total`` host contacts do not fit ``sim``'s contact buffer."""
    if total > sim.naconmax:
        raise SimulationBufferOverflowError(
            f"contact buffer overflow: {total} contacts in {sim.num_worlds} worlds but the "
            f"buffer holds {sim.naconmax} ({sim.contacts_per_world} per world); raise "
            "SimCfg.contacts_per_world (cm-train --contacts-per-world N) and rerun")


def write_contacts(sim: HostBuffers, lists: ContactLists, pyramidal: bool) -> None:
    """``lists`` into ``sim``'s contact buffer (world-major order), forces included when
    the simulator computes them; entries past the count are stale, as mujoco-warp's are
    (forces there are zero)."""
    total = int(sum(lists.count))
    check_capacity(sim, total)
    sim.nacon[0] = total
    forces = sim.contact_force_w if sim.has_contact_forces else None
    if forces is not None:
        forces.zero_()
    if total == 0:
        return
    counts = np.asarray(lists.count)
    sim.contact_geom[:total] = torch.from_numpy(np.concatenate(lists.geom).astype(np.int32))
    sim.contact_worldid[:total] = torch.from_numpy(
        np.repeat(np.asarray(lists.world, dtype=np.int32), counts))
    if forces is not None:
        forces[:total] = torch.from_numpy(contact_forces_world(lists, pyramidal)).to(
            forces.dtype)
