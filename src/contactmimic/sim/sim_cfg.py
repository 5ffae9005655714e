"""The simulation settings (``SimCfg``), the device they run on and the per-world contact and
constraint buffer sizes the simulator defaults to."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import torch

from contactmimic.errors import DeviceError
from contactmimic.sim.divergence import DivergenceCfg


@dataclass
class SimCfg:
    """Device-side simulation settings."""

    decimation: int = 4
    """Physics substeps per control step (dt 0.005 x 4 = 50 Hz policy)."""
    contacts_per_world: int | None = None
    """Contact slots per world; None sizes it from the scene (see ``estimate_buffers``)."""
    constraints_per_world: int | None = None
    """Constraint rows per world; None sizes it from the contacts and the joint limits."""
    use_cuda_graph: bool = True
    per_world_fields: tuple[str, ...] = ()
    """Model fields given one copy per world, besides those the env's events declare (the
    env adds those: ``managers/event_manager.py::model_fields``)."""
    overflow_check_interval: int = 24
    """Control steps between (host-synchronising) overflow checks; 0 disables the cadence
    (``check_overflow`` can still be called)."""
    divergence: DivergenceCfg = field(default_factory=DivergenceCfg)
    """Which worlds count as diverged after a physics step (``sim/divergence.py``)."""
    physics: str | None = None
    """Who runs the substeps: "mujoco" (MuJoCo's C library, CPU only, each world its own
    ``MjData`` stepped in threads; ``sim/mujoco_physics.py``), "mujoco-warp" (its kernels, any
    device), or None: the device's default (``sim/physics_choice.py``: mujoco on the CPU,
    mujoco-warp on CUDA). ``Simulator.physics`` is the engine chosen."""
    threads: int | None = None
    """Threads stepping the worlds with physics "mujoco" (None: the cores this process may
    use)."""


def resolve_device(device: str | None) -> str:
    """'cuda' / 'cuda:N' / 'cpu' / None (cuda if available, else cpu)."""
    if device is None:
        return "cuda:0" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise DeviceError(
                f"device '{device}' requested but no CUDA GPU is visible to torch; "
                "pass --device cpu (or check the NVIDIA driver / CUDA_VISIBLE_DEVICES)"
            )
        return device if ":" in device else "cuda:0"
    if device != "cpu":
        raise DeviceError(f"unknown device '{device}'; use 'cpu', 'cuda' or 'cuda:N'")
    return device


def estimate_buffers(mjm: mujoco.MjModel) -> tuple[int, int]:
    """Per-world contact and constraint capacities sized from the scene.

    Every geom that can collide with something may touch the ground or an object with up
    to 4 contact points (box-plane); the pyramidal cone gives 2*(condim-1) rows a contact.
    Joint limits and equality constraints add their own rows. A safety factor of 2 keeps
    crowded frames (a robot sitting on a chair) inside the buffer; if it still overflows,
    ``Simulator.check_overflow`` says which number to raise.
    """
    collidable = int(np.sum((mjm.geom_contype != 0) | (mjm.geom_conaffinity != 0)))
    contacts = max(16, 2 * 4 * collidable)
    rows_per_contact = 2 * (int(mjm.geom_condim.max(initial=3)) - 1)
    limits = int(np.sum(mjm.jnt_limited)) + int(mjm.neq) * 6
    constraints = contacts * rows_per_contact // 2 + limits + 16
    return contacts, constraints
