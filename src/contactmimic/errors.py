"""User-facing errors: one clear line naming the problem and the fix."""

from __future__ import annotations


class ContactMimicError(Exception):
    """Base class for errors caused by user input or the environment, not by a bug.

    The command-line tools catch these and print ``error: <message>`` as a single line
    instead of a traceback. Messages name the problem and how to fix it.
    """


class UnknownTaskError(ContactMimicError):
    """A task id that is not registered."""


class ClipFormatError(ContactMimicError):
    """A motion clip file that is missing, malformed or does not match the robot."""


class SimulationBufferOverflowError(ContactMimicError):
    """mujoco-warp reported that a contact or constraint buffer overflowed."""


class DeviceError(ContactMimicError):
    """A requested compute device (e.g. CUDA) is not available."""


class CheckpointError(ContactMimicError):
    """A checkpoint that cannot be loaded or does not match its task."""


class UndeclaredModelFieldError(ContactMimicError):
    """An event term writes a model field it does not declare (it would not be per world)."""
