"""What the library's tools use of a task's command terms, as protocols: a task family's
command provides them by having the members (no base class to derive from), and a tool
finds the term by what it provides, ``env.command_manager.find(ContactReference)``, never by
its name.

- ``ReferenceCommand``: a command that plays a reference clip (playback, the viewer, video
  markers, the deploy export);
- ``ContactReference``: a reference with commanded contact labels and an object (cm-eval's
  trajectory sets, the on/off check, the probe, the reference score, the viewer's contact
  toggles);
- ``MotionSetCommand``: a command over several motions that can follow one of them
  (cm-eval per motion, ``cm-play --motion``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    import torch

    from contactmimic.motion.clip import MotionClip
    from contactmimic.sim.entities import SceneContacts
    from contactmimic.sim.object_view import ObjectView


@runtime_checkable
class ReferenceCommand(Protocol):
    """A reference clip on device, followed per world from a time step."""

    clip: MotionClip
    """The (main) clip: its metadata names the target bodies and parts of a contact task."""
    num_frames: int
    time_steps: torch.Tensor
    """(N,) the reference time step of each world."""
    anchor_id: int
    """The robot body the reference is expressed around."""
    clip_body_names: tuple[str, ...]
    """The tracked bodies (keypoints), in observation order."""
    body_pos_relative_w: torch.Tensor
    """(N, bodies, 3) the reference keypoints re-expressed around the robot."""

    @property
    def body_pos_w(self) -> torch.Tensor:
        """(N, bodies, 3) the reference keypoints where the clip has them."""
        ...

    def start_at(self, env_mask: torch.Tensor, frame: int = 0) -> None:
        """The worlds in ``env_mask`` exactly on the reference at ``frame`` (no noise)."""
        ...


@runtime_checkable
class ContactReference(ReferenceCommand, Protocol):
    """A reference with contact labels c̄[t, b, p] over (contact body, object part) and an
    object in the scene, with the paper's trajectory sets (near / far keypoints, label on /
    off, object removed)."""

    contacts: SceneContacts
    """The robot's contacts with the objects over the label axes: |F|(b, p), d(b, p)."""
    object: ObjectView
    """The object the clip moves."""
    body_names: tuple[str, ...]
    """The contact bodies (label axis b)."""
    part_names: tuple[str, ...]
    """The object parts (label axis p)."""
    task_mask: torch.Tensor
    """(B, P) 1 on the task pairs (target bodies x target parts)."""
    ref_labels: torch.Tensor
    """(C * T, B, P) the labels of every clip, stacked along time."""
    orig_labels: torch.Tensor
    """(T, B, P) the main clip's labels."""
    override: torch.Tensor
    """(N, B) the test-time command override: -1 follow the clip, 0 off, 1 on."""

    @property
    def num_clips(self) -> int:
        """1 + the far (inflated-geometry) variants."""
        ...

    @property
    def frame(self) -> torch.Tensor:
        """(N,) each world's row of the stacked reference arrays."""
        ...

    @property
    def joint_pos(self) -> torch.Tensor:
        """(N, joints) the reference joint positions."""
        ...

    @property
    def robot_body_pos_w(self) -> torch.Tensor:
        """(N, bodies, 3) the robot's tracked bodies."""
        ...

    @property
    def target_labels(self) -> torch.Tensor:
        """(N, B, P) the commanded labels this step."""
        ...

    @property
    def contact_command(self) -> torch.Tensor:
        """(N, B) the contact command the policy is conditioned on."""
        ...

    def reference_around_robot(self, frame: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The reference bodies of rows ``frame`` re-expressed around the robot as it is."""
        ...

    def start_episode(self, env_mask: torch.Tensor, frame: int = 0, far: bool = False,
                      flip: bool = False, removed: bool = False) -> None:
        """The worlds in ``env_mask`` at ``frame`` of one trajectory set, on the reference."""
        ...

    def switch_trajectory(self, env_mask: torch.Tensor, far: bool, removed: bool) -> None:
        """Mid-episode: follow the near or far keypoints, park or restore the object."""
        ...

    def set_contact_override(self, value: float | None,
                             bodies: Sequence[str] | None = None) -> None:
        """Force the task labels of ``bodies`` on (1) or off (0); None follows the clip."""
        ...


@runtime_checkable
class MotionSetCommand(Protocol):
    """A command over several motions, each world following one."""

    motion_names: tuple[str, ...]

    def focus_motion(self, name: str | None) -> None:
        """Every world draws motion ``name`` from now on (None: all of them again); an
        unknown name is one error listing the motions."""
        ...


def class_may_provide(cls: type, protocol: type) -> bool:
    """Whether instances of ``cls`` can provide ``protocol``, judged on the class before
    one is built (a task's config): it has every method and property the protocol names
    (the attributes are set when an instance is built)."""
    for base in protocol.__mro__:
        if base is object or base is Protocol or not getattr(base, "_is_protocol", False):
            continue
        for name, value in vars(base).items():
            if name.startswith("_") or not (callable(value) or isinstance(value, property)):
                continue
            if not hasattr(cls, name):
                return False
    return True
