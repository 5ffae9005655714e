"""One policy for several motions: ``Contact-Multi`` (``cm-train --task Contact-Multi --clips
A.npz B.npz ... [--mix-contact-groups A:B --mix-contact-prob 0.3]``) and the registered
set ``Chair-Motions`` (Sit-And-Squat, Lean-Backrest-I and Step-Foot-Chair in one policy).
The recipe is ``config/g1/multi_env_cfg.py``; docs/tasks.md describes what the policy sees."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

from contactmimic.registry import TaskSpec, register_task
from contactmimic.rl.runner_cfg import RunnerCfg
from contactmimic.tasks.contact.lean_backrest_i import LEAN_BACKREST_I
from contactmimic.tasks.contact.settings import (
    MotionSettings,
    clip_key_joint,
    clip_motion_names,
)
from contactmimic.tasks.contact.sit_and_squat import SIT_AND_SQUAT
from contactmimic.tasks.contact.step_foot_chair import STEP_FOOT_CHAIR

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg

CHAIR_MOTIONS: tuple[MotionSettings, ...] = (SIT_AND_SQUAT, LEAN_BACKREST_I, STEP_FOOT_CHAIR)
"""The chair motions trained together by ``Chair-Motions``."""


def _clips_env_cfg(**options: Any) -> EnvCfg:  # Any: task options
    from contactmimic.tasks.contact.config.g1.multi_env_cfg import make_contact_multi_env_cfg

    return make_contact_multi_env_cfg(**options)


def _chair_motion_names(**_options: Any) -> list[str]:  # Any: task options
    return [m.name for m in CHAIR_MOTIONS]


def _set_env_cfg(motions: tuple[MotionSettings, ...]) -> EnvCfg:
    from contactmimic.tasks.contact.config.g1.multi_env_cfg import make_multi_contact_env_cfg

    return make_multi_contact_env_cfg(motions)


register_task(TaskSpec(
    name="Contact-Multi",
    env_cfg=_clips_env_cfg,
    runner_cfg=functools.partial(RunnerCfg, experiment_name="contact_multi"),
    description="several labelled clips (--clips) in one policy",
    info={"variant": "full", "multi_motion": True},
    options=("clips", "mix_contact_groups", "mix_contact_prob"),
    key_joint=clip_key_joint,
    motions=clip_motion_names,
))

register_task(TaskSpec(
    name="Chair-Motions",
    env_cfg=functools.partial(_set_env_cfg, CHAIR_MOTIONS),
    runner_cfg=functools.partial(RunnerCfg, experiment_name="chair_motions"),
    description="Sit-And-Squat, Lean-Backrest-I and Step-Foot-Chair in one policy",
    info={"key_joint": "left_hip_pitch_joint", "variant": "full", "multi_motion": True,
          "motions": [m.name for m in CHAIR_MOTIONS]},
    key_joint=clip_key_joint,
    motions=_chair_motion_names,
))
