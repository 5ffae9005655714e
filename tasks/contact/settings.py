"""What a contact motion module needs to register its tasks, without the simulator: the
per-motion settings, the four variants and the clip paths (``motion_settings.py``'s, given
on here), ``register_contact_motion`` (and with it the list of the family's motions,
``registered_motions``) and the key joint of a clip. The env config is built by
``config/g1/env_cfg.py`` when a task is made, so ``cm-train --list`` and argument errors
answer before torch, warp and MuJoCo are imported; the recipe reads the settings from
``motion_settings.py``, below this module, not from here."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal

from contactmimic.tasks.contact.motion_settings import (
    VARIANTS,
    MotionSettings,
    Variant,
    clip_path,
    far_clips,
    motion_name,
)

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg

__all__ = [
    "MOTIONS", "VARIANTS", "MotionSettings", "Variant", "clip_key_joint", "clip_motion_names",
    "clip_path", "contact_env_cfg", "far_clips", "motion_name", "register_contact_motion",
    "registered_motions",
]


def clip_key_joint(metadata: Mapping[str, Any]) -> str:
    """The key joint of a clip of the family's tasks, from its metadata's target bodies
    (``TaskSpec.key_joint``; the G1's table, ``config/g1/key_joints.py``)."""
    from contactmimic.tasks.contact.config.g1.key_joints import key_joint_for

    return key_joint_for(list(metadata.get("target_bodies", [])))


MOTIONS: dict[str, MotionSettings] = {}
"""Every motion registered with ``register_contact_motion``, by name (``registered_motions``
imports the motion modules first)."""


def registered_motions() -> tuple[MotionSettings, ...]:
    """The family's motions (one module each, four task ids per motion), sorted by name:
    the one list of them that tools and tests read."""
    from contactmimic.registry import list_tasks

    list_tasks()  # imports every task module, so every motion module registers
    return tuple(MOTIONS[name] for name in sorted(MOTIONS))


def contact_env_cfg(m: MotionSettings, variant: Variant = "full",
                    mode: Literal["balanced", "tp_fp"] | None = None) -> EnvCfg:
    """``config/g1/env_cfg.make_contact_env_cfg``, imported when a task is built; ``mode``
    (``cm-train --mode``) replaces the motion's label-matching mode (paper Table 7)."""
    from contactmimic.tasks.contact.config.g1.env_cfg import make_contact_env_cfg

    return make_contact_env_cfg(m if mode is None else dataclasses.replace(m, mode=mode),
                                variant)


def register_contact_motion(m: MotionSettings) -> None:
    """Register <Task>, <Task>-Keypoint-Only, <Task>-No-Aug and <Task>-Onboard for one
    motion."""
    from contactmimic.registry import TaskSpec, register_task
    from contactmimic.rl.runner_cfg import RunnerCfg

    for suffix, (variant, what) in VARIANTS.items():
        register_task(
            TaskSpec(
                name=f"{m.name}{suffix}",
                env_cfg=functools.partial(contact_env_cfg, m, variant),
                runner_cfg=functools.partial(
                    RunnerCfg, experiment_name=(m.name + suffix).lower().replace("-", "_")),
                description=f"{m.name}: {what}",
                info={"key_joint": m.key_joint, "motion": m.name, "variant": variant},
                options=() if variant == "keypoint_only" else ("mode",),
                key_joint=clip_key_joint,
            )
        )
    MOTIONS[m.name] = m


# Any: task options
def clip_motion_names(clips: Sequence[str] | None = None, **_options: Any) -> list[str]:
    """The motions of a policy of ``--clips`` (``TaskSpec.motions`` of Contact-Multi), from
    the clips' metadata alone: numpy, no simulator."""
    from contactmimic.motion.clip import load_clip_metadata, resolve_clip_path

    names: list[str] = []
    for clip in clips or ():
        path = resolve_clip_path(clip)
        names.append(motion_name(load_clip_metadata(path).get("name"), path, names))
    return names
