"""The env config of Contact-Clip for the G1: the ContactMimic recipe on any labelled clip
with its object, the settings read from the clip's metadata and the command line
(``mdp/clip_command.py`` checks the clip and holds the command)."""

from __future__ import annotations

import dataclasses
from typing import Literal

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import resolve_clip_path
from contactmimic.motion.targets import parse_target_pairs
from contactmimic.robots.g1 import robot_cfg
from contactmimic.tasks.contact.config.g1.env_cfg import make_contact_env_cfg
from contactmimic.tasks.contact.config.g1.key_joints import key_joint_for
from contactmimic.tasks.contact.mdp.clip_command import (
    MAKE_CLIP,
    MODES,
    ClipContactCommandCfg,
    check_contact_clip,
    far_clip_for,
)
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommandCfg
from contactmimic.tasks.contact.motion_settings import MotionSettings, Variant


def make_contact_clip_env_cfg(
    clip: str | None = None,
    target: str | None = None,
    mode: Literal["balanced", "tp_fp"] | None = None,
    variant: Variant = "full",
) -> EnvCfg:
    """The env config of ``Contact-Clip`` (``variant`` as the ten tasks' three ids)."""
    if not clip:
        raise ContactMimicError(
            "Contact-Clip needs --clip CLIP.npz (a labelled clip with its object; make one with "
            f"`{MAKE_CLIP.format(clip='data/my/NAME.npz')}`)"
        )
    data = check_contact_clip(clip, robot_cfg().joint_names)
    path = resolve_clip_path(clip)
    mode = mode or data.metadata.get("mode", "balanced")
    if mode not in MODES:
        raise ContactMimicError(f"--mode {mode!r}: use one of {', '.join(MODES)}")
    bodies, parts = list(data.metadata["target_bodies"]), list(data.metadata["target_parts"])
    if target is not None:
        bodies, parts = parse_target_pairs(target, data.contact_body_names, data.object_part_names)
    settings = MotionSettings(
        name=str(data.metadata.get("name") or path.stem),
        clip=str(path),
        far_clip=far_clip_for(data, path),
        mode=mode,
        key_joint=key_joint_for(bodies),
    )
    cfg = make_contact_env_cfg(settings, variant)
    motion = cfg.commands["motion"]
    assert isinstance(motion, ContactMotionCommandCfg)  # make_contact_env_cfg's
    fields = {f.name: getattr(motion, f.name) for f in dataclasses.fields(motion)
              if f.name != "class_type"}
    cfg.commands["motion"] = ClipContactCommandCfg(**fields, target_bodies=bodies,
                                                   target_parts=parts)
    return cfg
