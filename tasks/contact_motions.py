"""The ten ContactMimic motions, each as <Task> (ContactMimic), <Task>-Keypoint-Only
(BeyondMimic baseline) and <Task>-No-Aug (ablation): 30 task ids."""

from contactmimic.envs.contact_cfg import MotionSettings, make_contact_env_cfg
from contactmimic.registry import TaskSpec, register_task
from contactmimic.rl.runner_cfg import RunnerCfg


def _clip(name: str) -> str:
    return f"data/humoto_clips/{name}.npz"


def _m(
    name: str, stem: str, mode: str, key_joint: str, p_remove: float = 0.3, far: bool = True
) -> MotionSettings:
    return MotionSettings(
        name=name,
        clip=_clip(stem),
        far_clip=_clip(f"{stem}_far") if far else None,
        mode=mode,
        p_remove=p_remove,
        key_joint=key_joint,
    )


MOTIONS = (
    _m("Wipe-Whiteboard", "wipe_whiteboard", "tp_fp", "right_wrist_pitch_joint"),
    _m("Sit-Front-Table", "sit_front_table", "balanced", "waist_pitch_joint"),
    _m("Lean-Backrest-I", "lean_backrest_i", "balanced", "left_hip_pitch_joint"),
    _m("Lean-Backrest-II", "lean_backrest_ii", "balanced", "left_hip_pitch_joint"),
    _m("Step-Foot-Chair", "step_foot_chair", "balanced", "right_knee_joint"),
    _m("Sit-On-Table", "sit_on_table", "balanced", "left_hip_pitch_joint", p_remove=0.0),
    _m("Lean-Against-Table", "lean_against_table", "balanced", "waist_pitch_joint"),
    _m("Sit-And-Squat", "sit_and_squat", "balanced", "left_knee_joint", far=False),
    _m("Kick-Chair", "kick_chair", "tp_fp", "right_knee_joint"),
    _m("Pick-Up-Box", "pick_up_box", "tp_fp", "left_shoulder_pitch_joint"),
)

VARIANTS = {
    "": ("full", "ContactMimic"),
    "-Keypoint-Only": (
        "keypoint_only",
        "BeyondMimic baseline: no contact obs/rewards, contact clip only",
    ),
    "-No-Aug": ("no_aug", "ablation: contact obs/rewards, no augmentation"),
}

for _motion in MOTIONS:
    for _suffix, (_variant, _what) in VARIANTS.items():
        register_task(
            TaskSpec(
                name=f"{_motion.name}{_suffix}",
                env_cfg=lambda m=_motion, v=_variant: make_contact_env_cfg(m, v),
                runner_cfg=lambda m=_motion, s=_suffix: RunnerCfg(
                    experiment_name=(m.name + s).lower().replace("-", "_")
                ),
                description=f"{_motion.name}: {_what}",
            )
        )
