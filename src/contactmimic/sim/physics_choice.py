"""Which engine runs a simulation's physics (``SimCfg.physics``), without importing either:
the command-line tools check the choice before torch and warp start."""

from __future__ import annotations

from contactmimic.errors import ContactMimicError

PHYSICS_ENGINES = ("mujoco", "mujoco-warp")
"""``mujoco``: MuJoCo's C library, CPU only, each world its own ``MjData`` stepped in threads
(``sim/mujoco_physics.py``); ``mujoco-warp``: mujoco-warp's kernels, on any device."""


def default_physics(device: str) -> str:
    """The engine a device gets when none is named: MuJoCo's C library on the CPU (the faster
    there), mujoco-warp on CUDA."""
    return "mujoco" if device.startswith("cpu") else "mujoco-warp"


def check_physics(physics: str | None, device: str) -> str:
    """The engine to use (``physics``, or the device's default when None); one error naming
    the choices for an unknown engine or one the device cannot run."""
    if physics is None:
        return default_physics(device)
    if physics not in PHYSICS_ENGINES:
        raise ContactMimicError(
            f"unknown physics {physics!r}; choose from {', '.join(PHYSICS_ENGINES)}")
    if physics == "mujoco" and not device.startswith("cpu"):
        raise ContactMimicError(
            f"physics 'mujoco' runs on the CPU, not on {device}; choose from mujoco (CPU) "
            "or mujoco-warp (any device), or use --device cpu")
    return physics
