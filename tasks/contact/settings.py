"""What a contact motion module needs to register its tasks, without the simulator: the
per-motion settings, the four variants, ``register_contact_motion`` (and with it the list
of the family's motions, ``registered_motions``) and the key joint of a clip. The env
config is built by ``config/g1/env_cfg.py`` when a task is made, so ``cm-train --list`` and
argument errors answer before torch, warp and MuJoCo are imported."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from contactmimic.motion.far_variants import FAR_INFLATIONS_M, far_clip_stem

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg

Variant = Literal["full", "keypoint_only", "no_aug", "onboard"]


@dataclass(frozen=True)
class MotionSettings:
    """Per-motion settings (paper table: per-motion training settings)."""

    name: str
    clip: str
    far_clip: str | tuple[str, ...] | None
    """The far (inflated-geometry) clip, or its variants (``far_clips(stem)``: one per
    inflation; each far episode draws one); None: no far keypoints."""
    mode: Literal["balanced", "tp_fp"]
    p_remove: float = 0.3
    p_flip: float = 0.2
    p_far: float = 0.3
    """Probability of the far (inflated-geometry) keypoints; the paper gives none, ours."""
    key_joint: str = "waist_pitch_joint"
    """The joint whose torque the evaluation reports (cm-eval)."""
    stand_ratio: float = 0.2
    """Share of the episodes standing still at frame 0 in the scene (the authors' release;
    every variant, baselines included: it is not a label augmentation)."""


VARIANTS: dict[str, tuple[Variant, str]] = {
    "": ("full", "ContactMimic"),
    "-Keypoint-Only": (
        "keypoint_only",
        "BeyondMimic baseline: no contact obs/rewards, contact clip only",
    ),
    "-No-Aug": ("no_aug", "ablation: contact obs/rewards, no augmentation"),
    "-Onboard": ("onboard", "ContactMimic, actor on onboard sensing only (no motion capture)"),
}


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


def motion_name(metadata_name: str | None, path: Path, taken: Sequence[str]) -> str:
    """The name of the motion of clip ``path`` among the motions ``taken`` already: its
    metadata's name, else its file stem; the stem, then the path, where that is taken."""
    name = str(metadata_name or path.stem)
    if name in taken:
        name = path.stem if path.stem not in taken else str(path)
    return name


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


def clip_path(stem: str) -> str:
    return f"data/humoto_clips/{stem}.npz"


def far_clips(stem: str, inflations_m: tuple[float, ...] = FAR_INFLATIONS_M) -> tuple[str, ...]:
    """The far variants of shipped clip ``stem``: ``<stem>_far_<mm>mm`` per inflation."""
    return tuple(clip_path(far_clip_stem(stem, d)) for d in inflations_m)
