"""Contact-Clip: ContactMimic on any labelled clip with its object (``cm-train --task
Contact-Clip --clip my.npz [--target body:part,...] [--mode balanced|tp_fp]``). Registers
Contact-Clip, Contact-Clip-Keypoint-Only, Contact-Clip-No-Aug and Contact-Clip-Onboard;
settings come from the clip's metadata (docs/tasks.md), the options are recorded in the run
for cm-play / cm-eval."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

from contactmimic.registry import TaskSpec, register_task
from contactmimic.rl.runner_cfg import RunnerCfg
from contactmimic.tasks.contact.settings import VARIANTS, Variant, clip_key_joint

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg


def _env_cfg(variant: Variant, **options: Any) -> EnvCfg:  # Any: task options
    """``config/g1/clip_env_cfg.make_contact_clip_env_cfg``, imported when the task is
    built."""
    from contactmimic.tasks.contact.config.g1.clip_env_cfg import make_contact_clip_env_cfg

    return make_contact_clip_env_cfg(variant=variant, **options)


for _suffix, (_variant, _what) in VARIANTS.items():
    register_task(
        TaskSpec(
            name=f"Contact-Clip{_suffix}",
            env_cfg=functools.partial(_env_cfg, _variant),
            runner_cfg=functools.partial(
                RunnerCfg, experiment_name=f"contact_clip{_suffix}".lower().replace("-", "_")),
            description=f"any labelled clip (--clip): {_what}",
            info={"variant": _variant},
            options=("clip", "target", "mode"),
            key_joint=clip_key_joint,
        )
    )
