"""ContactMimic: contact-conditioned humanoid motion tracking on mujoco-warp."""

from contactmimic.errors import ContactMimicError

__all__ = ["ContactMimicError"]
__version__ = "0.1.0"
