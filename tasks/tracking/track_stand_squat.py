"""Track-Stand-Squat: BeyondMimic keypoint tracking of the authored stand/squat clip."""

from contactmimic.registry import TaskSpec, register_task
from contactmimic.rl.runner_cfg import RunnerCfg
from contactmimic.tasks.tracking.recipe import make_tracking_env_cfg

CLIP = "data/humoto_clips/stand_squat.npz"

register_task(
    TaskSpec(
        name="Track-Stand-Squat",
        env_cfg=lambda: make_tracking_env_cfg(CLIP, episode_length_s=10.0),
        runner_cfg=lambda: RunnerCfg(experiment_name="track_stand_squat"),
        description="G1 keypoint tracking (BeyondMimic recipe) of an 8 s stand-squat-stand clip",
    )
)
