"""Contact-Clip: ContactMimic on any labelled clip with its object (``cm-train --task
Contact-Clip --clip my.npz [--target body:part,...] [--mode balanced|tp_fp]``). Registers
Contact-Clip, Contact-Clip-Keypoint-Only and Contact-Clip-No-Aug; settings come from the
clip's metadata (docs/tasks.md), the options are recorded in the run for cm-play / cm-eval.
"""

import functools

from contactmimic.registry import TaskSpec, register_task
from contactmimic.rl.runner_cfg import RunnerCfg
from contactmimic.tasks.contact.clip_command import make_contact_clip_env_cfg
from contactmimic.tasks.contact.recipe import VARIANTS

for _suffix, (_variant, _what) in VARIANTS.items():
    register_task(
        TaskSpec(
            name=f"Contact-Clip{_suffix}",
            env_cfg=functools.partial(make_contact_clip_env_cfg, variant=_variant),
            runner_cfg=functools.partial(
                RunnerCfg, experiment_name=f"contact_clip{_suffix}".lower().replace("-", "_")),
            description=f"any labelled clip (--clip): {_what}",
            info={"variant": _variant},
            options=("clip", "target", "mode"),
        )
    )
