"""Net contact forces between sets of geoms, reduced on device from mujoco-warp's contact
buffer once per control step.

The simulator computes every contact's world-frame force after the last substep
(``Simulator.enable_contact_forces``). A ``GeomPairForceReducer`` sums them into *slots*:
a slot is a pair of geom sets (side A, side B), and its value is the net force side A
exerts on side B (MuJoCo's contact-sensor "netforce" convention: a contact counts with
sign +1 when its first geom is on side A, -1 when the order is reversed). The geom-pair ->
slot and sign tables are built once; a reduction zeroes the (world, slot) sums and runs one
warp kernel, a thread per entry of the contact buffer that returns at once past ``nacon``
(the slot and sign lookup, the signed force, an atomic add into its (world, slot) row): its
work follows the live contacts, not the buffer's capacity, with no host synchronisation and
nothing that breaks CUDA-graph capture. On warp's CPU device the threads run in order, so
each row sums its contacts in buffer order (as a sequential ``index_add_`` does); on a card
the atomic adds may sum a row's contacts in another order (float sums differ in the last
bits).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import mujoco
import numpy as np
import torch
import warp as wp

from contactmimic.errors import ContactMimicError
from contactmimic.sim.contact_kernels import reduce_slots

if TYPE_CHECKING:
    from contactmimic.sim.simulator import Simulator


@dataclass(frozen=True)
class ContactSlot:
    """The net contact force between geoms ``side_a`` and geoms ``side_b`` (geom ids)."""

    name: str
    side_a: tuple[int, ...]
    side_b: tuple[int, ...]


class ContactBuffer(Protocol):
    """What a reducer reads (``Simulator`` provides it)."""

    num_worlds: int
    naconmax: int
    nacon: torch.Tensor
    contact_geom: torch.Tensor
    contact_worldid: torch.Tensor

    @property
    def contact_force_w(self) -> torch.Tensor: ...

    def launch(self, name: str, fn: Callable[[], None]) -> None: ...


def body_geoms(mjm: mujoco.MjModel, body: str) -> tuple[int, ...]:
    """Ids of the geoms of body ``body`` (not of its children)."""
    bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, body)
    if bid < 0:
        raise ContactMimicError(f"body '{body}' is not in the scene; check the contact config")
    return tuple(int(g) for g in np.flatnonzero(mjm.geom_bodyid == bid))


def geom_ids(mjm: mujoco.MjModel, names: Sequence[str]) -> tuple[int, ...]:
    """Ids of the named geoms."""
    ids = []
    for name in names:
        gid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid < 0:
            raise ContactMimicError(f"geom '{name}' is not in the scene; check the contact config")
        ids.append(int(gid))
    return tuple(ids)


def slot_tables(ngeom: int, slots: Sequence[ContactSlot]) -> tuple[np.ndarray, np.ndarray]:
    """(ngeom, ngeom) slot of each ordered geom pair (-1: of no interest) and its sign."""
    slot_of = np.full((ngeom, ngeom), -1, dtype=np.int64)
    sign_of = np.zeros((ngeom, ngeom), dtype=np.float32)
    for s, slot in enumerate(slots):
        a = np.asarray(slot.side_a, dtype=np.int64)
        b = np.asarray(slot.side_b, dtype=np.int64)
        both = set(slot.side_a) & set(slot.side_b)
        if both:
            raise ContactMimicError(
                f"contact slot '{slot.name}' has geoms {sorted(both)} on both sides; "
                "a geom can only be on one side of a slot"
            )
        if a.size == 0 or b.size == 0:
            raise ContactMimicError(f"contact slot '{slot.name}' has an empty side")
        if a.min() < 0 or b.min() < 0 or max(a.max(), b.max()) >= ngeom:
            raise ContactMimicError(f"contact slot '{slot.name}' names a geom id out of range")
        ia, ib = np.meshgrid(a, b, indexing="ij")
        taken = slot_of[ia, ib]
        if (taken >= 0).any():
            k = np.argwhere(taken >= 0)[0]
            other = slots[int(taken[k[0], k[1]])].name
            raise ContactMimicError(
                f"geom pair ({a[k[0]]}, {b[k[1]]}) is in contact slots '{other}' and "
                f"'{slot.name}'; a geom pair can count for one slot only"
            )
        slot_of[ia, ib] = slot_of[ib, ia] = s
        sign_of[ia, ib] = 1.0
        sign_of[ib, ia] = -1.0
    return slot_of, sign_of


class GeomPairForceReducer:
    """(num_worlds, num_slots, 3) net contact force of each slot, from the contact buffer.

    ``net_force()`` reduces the buffer as it is now; ``latest_net_force`` is the result of
    the last reduction (a persistent view: zero until the first one). Register
    ``net_force`` with ``Simulator.run_after_physics`` (``attach_reducer`` does) to reduce
    once per control step.
    """

    def __init__(
        self, mjm: mujoco.MjModel, slots: Sequence[ContactSlot], contacts: ContactBuffer
    ) -> None:
        self.slots = tuple(slots)
        self.names = tuple(s.name for s in self.slots)
        if len(set(self.names)) != len(self.names):
            raise ContactMimicError("contact slot names must be unique")
        if mjm.nflex > 0:  # flex contacts have geom -1: they would need their own lookup
            raise ContactMimicError(
                "contact slots are geom pairs: scenes with flexes are not supported"
            )
        self.contacts = contacts
        self.ngeom = int(mjm.ngeom)
        dev = contacts.nacon.device
        slot_of, sign_of = slot_tables(self.ngeom, self.slots)
        # -1: a pair of no interest, which the kernel skips
        self._slot_of_pair = wp.from_torch(
            torch.as_tensor(slot_of.reshape(-1).astype(np.int32), device=dev))
        self._sign_of_pair = wp.from_torch(torch.as_tensor(sign_of.reshape(-1), device=dev))
        self.num_worlds = contacts.num_worlds
        self.num_slots = len(self.slots)
        # one row per (world, slot)
        self._sums_t = torch.zeros(self.num_worlds * self.num_slots, 3, device=dev)
        self._sums = wp.from_torch(self._sums_t)
        self.latest_net_force = self._sums_t.view(self.num_worlds, self.num_slots, 3)
        self._inputs: list[object] | None = None
        """The kernel's inputs, views of the buffer (made at the first reduction: the forces
        exist once the simulator computes them)."""
        self._launch_name = f"contact_reduction_{id(self)}"
        """This reducer's own name for the simulator's cached graph of its launch."""

    def slot_index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ContactMimicError(
                f"contact slot '{name}' is not reduced here; declare it in the scene "
                "(a pair of SceneCfg.sensors, or an object of SceneCfg.objects)"
            ) from None

    def slot_indices(self, names: Sequence[str]) -> torch.Tensor:
        """Device index tensor of the named slots, for gathering from ``latest_net_force``."""
        return torch.tensor(
            [self.slot_index(n) for n in names],
            dtype=torch.long,
            device=self.latest_net_force.device,
        )

    def net_force(self) -> torch.Tensor:
        """Reduce the contact buffer now: (N, S, 3) net force side A exerts on side B, in
        the world frame. Returns ``latest_net_force`` (overwritten by the next call)."""
        if self.num_slots == 0:
            return self.latest_net_force
        if self._inputs is None:
            c = self.contacts
            self._inputs = [
                wp.from_torch(c.nacon), wp.from_torch(c.contact_geom),
                wp.from_torch(c.contact_worldid), wp.from_torch(c.contact_force_w),
                self._slot_of_pair, self._sign_of_pair, self.ngeom, self.num_worlds,
                self.num_slots, self._sums]
        self.contacts.launch(self._launch_name, self._reduce)
        return self.latest_net_force

    def _reduce(self) -> None:
        self._sums.zero_()
        wp.launch(reduce_slots, dim=self.contacts.naconmax, inputs=self._inputs)


def attach_reducer(sim: Simulator, slots: Sequence[ContactSlot]) -> GeomPairForceReducer:
    """A reducer over ``sim``'s contact buffer, refreshed after every physics step (turns
    the simulator's contact forces on when there is something to reduce)."""
    reducer = GeomPairForceReducer(sim.mj_model, slots, sim)
    if reducer.num_slots > 0:
        sim.enable_contact_forces()
        sim.run_after_physics(reducer.net_force)
    return reducer
