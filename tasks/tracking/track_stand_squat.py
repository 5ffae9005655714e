"""Track-Stand-Squat: BeyondMimic keypoint tracking of the authored stand/squat clip."""

from __future__ import annotations

from typing import TYPE_CHECKING

from contactmimic.registry import TaskSpec, register_task
from contactmimic.rl.runner_cfg import RunnerCfg

if TYPE_CHECKING:
    from contactmimic.envs.env_cfg import EnvCfg

CLIP = "data/humoto_clips/stand_squat.npz"


def _env_cfg() -> EnvCfg:
    # the recipe (and with it the simulator) is imported when the task is built
    from contactmimic.tasks.tracking.config.g1.env_cfg import make_tracking_env_cfg

    return make_tracking_env_cfg(CLIP, episode_length_s=10.0)


register_task(
    TaskSpec(
        name="Track-Stand-Squat",
        env_cfg=_env_cfg,
        runner_cfg=lambda: RunnerCfg(experiment_name="track_stand_squat"),
        description="G1 keypoint tracking (BeyondMimic recipe) of an 8 s stand-squat-stand clip",
    )
)
