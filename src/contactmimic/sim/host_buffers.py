"""What the C engine (``sim/mujoco_physics.py``, ``sim/host_contacts.py``) reads and writes
of the simulator it steps: the compiled model, the mujoco-warp data, the per-world model
fields, the torch views of the state and of the contact buffer. The ``Simulator`` has all of
it and hands itself over; the engine names only this, so it does not import the simulator
that builds it."""

from __future__ import annotations

from typing import Any, Protocol

import torch


class HostBuffers(Protocol):
    """The simulator's side of a step on MuJoCo's C library."""

    @property
    def num_worlds(self) -> int: ...

    @property
    def mj_model(self) -> Any: ...  # Any: mujoco.MjModel (mujoco ships no types)

    @property
    def wp_data(self) -> Any: ...  # Any: mujoco_warp's Data (no types either)

    @property
    def per_world_fields(self) -> tuple[str, ...]: ...

    def model_field(self, name: str) -> torch.Tensor: ...

    @property
    def time(self) -> torch.Tensor: ...

    @property
    def qpos(self) -> torch.Tensor: ...

    @property
    def naconmax(self) -> int: ...

    @property
    def contacts_per_world(self) -> int: ...

    @property
    def nacon(self) -> torch.Tensor: ...

    @property
    def contact_geom(self) -> torch.Tensor: ...

    @property
    def contact_worldid(self) -> torch.Tensor: ...

    @property
    def contact_dist(self) -> torch.Tensor: ...

    @property
    def contact_frame(self) -> torch.Tensor: ...

    @property
    def has_contact_forces(self) -> bool: ...

    @property
    def contact_force_w(self) -> torch.Tensor: ...
