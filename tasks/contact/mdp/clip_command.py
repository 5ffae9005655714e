"""The generic contact task's clip and command: ContactMimic on any labelled clip with its
object (e.g. one made by ``tools/import_humoto.py``), with the settings read from the clip's
metadata and the command line (``cm-train --task Contact-Clip --clip my.npz [--target ...]
[--mode ...]``; the task is ``tasks/contact/contact_clip.py``, its env recipe per robot
``config/<robot>/clip_env_cfg.py``).

A clip is checked before anything is built: every missing piece is one error line naming it
and the command that makes a complete clip."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from contactmimic.errors import ClipFormatError, ContactMimicError
from contactmimic.managers.command_manager import CommandTerm
from contactmimic.motion.clip import MotionClip, load_clip, resolve_clip_path
from contactmimic.motion.far_variants import far_variant_paths
from contactmimic.objects.parts import qualified_part_names
from contactmimic.objects.serialize import scene_objects_from_metadata
from contactmimic.tasks.contact.mdp.contact_command import (
    ContactMotionCommand,
    ContactMotionCommandCfg,
)
from contactmimic.tasks.contact.mdp.contact_labels import task_mask_of

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

MODES = ("balanced", "tp_fp")
MAKE_CLIP = "python tools/import_humoto.py SEQ.glb --part-map map.json --out {clip}"


def _incomplete(path: Path, what: str) -> ClipFormatError:
    return ClipFormatError(
        f"clip {path} {what}; Contact-Clip needs a labelled clip with its object, make one "
        f"with `{MAKE_CLIP.format(clip=path)}`"
    )


def check_contact_clip(path: str | Path, joint_names: Sequence[str]) -> MotionClip:
    """Load ``path`` and check that it holds what a contact task needs: the robot's
    ``joint_names``, contact labels, the object description matching the part names, the
    target pairs."""
    p = resolve_clip_path(path)
    if not p.is_file():
        raise ClipFormatError(
            f"--clip {path}: no such file; make the clip with `{MAKE_CLIP.format(clip=path)}`"
        )
    clip = load_clip(p, expected_joint_names=joint_names)
    if clip.contact_labels is None:
        raise _incomplete(p, "has no contact_labels")
    if not clip.object_name or "object" not in clip.metadata:
        raise _incomplete(p, "has no object (metadata 'object', the object's geometry)")
    try:
        objects = scene_objects_from_metadata(clip.metadata)
    except ContactMimicError as exc:
        raise _incomplete(p, f"has a malformed object description ({exc})") from exc
    parts = list(qualified_part_names(objects))
    if list(clip.object_part_names) != parts:
        raise _incomplete(
            p, f"names parts {list(clip.object_part_names)} but its objects have {parts}")
    missing = [k for k in ("target_bodies", "target_parts") if k not in clip.metadata]
    if missing:
        raise _incomplete(p, f"has no {' / '.join(missing)} in its metadata")
    return clip


def far_clip_for(clip: MotionClip, path: Path) -> tuple[str, ...] | None:
    """The far clips the env samples from: every variant of ``metadata["far_variants"]``
    (5, 7.5 and 10 cm for an import), else the shipped clips' ``<stem>_far_<mm>mm.npz``
    beside the clip, else None (no far augmentation). A listed variant that is missing, or
    one of other joints, another length or without labels, is an error."""
    fars = far_variant_paths(path, clip.metadata)
    if not fars:
        return None
    for far in fars:
        if not far.is_file():
            raise ClipFormatError(
                f"clip {path} lists the far variant {far.name} but {far} does not exist; "
                f"write it again with `{MAKE_CLIP.format(clip=path)}`"
            )
        other = load_clip(far, expected_joint_names=clip.joint_names)
        if other.num_frames != clip.num_frames or other.contact_labels is None:
            raise ClipFormatError(
                f"far clip {far} has {other.num_frames} frames"
                + ("" if other.contact_labels is not None else " and no labels")
                + f", {path} has {clip.num_frames}; write both with "
                f"`{MAKE_CLIP.format(clip=path)}`"
            )
    return tuple(str(f) for f in fars)


class ClipContactCommand(ContactMotionCommand):
    """The contact command with the target pairs of the command line: the clip's metadata
    (which evaluation and the viewer read) and the task mask are replaced by them."""

    def __init__(self, cfg: ClipContactCommandCfg, env: ManagerBasedRLEnv) -> None:
        super().__init__(cfg, env)
        target_bodies, target_parts = cfg.target_bodies, cfg.target_parts
        if target_bodies is None or target_parts is None:
            return
        self.clip.metadata["target_bodies"] = list(target_bodies)
        self.clip.metadata["target_parts"] = list(target_parts)
        self.task_mask = task_mask_of(self.body_names, self.part_names, target_bodies,
                                      target_parts, self.device)


@dataclass(kw_only=True)
class ClipContactCommandCfg(ContactMotionCommandCfg):
    """``ClipContactCommand``: the contact command with the target pairs given."""

    class_type: type[CommandTerm] = ClipContactCommand
    target_bodies: list[str] | None = None
    target_parts: list[str] | None = None
