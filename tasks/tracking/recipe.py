"""The BeyondMimic keypoint-tracking recipe for the G1 (facts: rewards, observations,
terminations, pushes, start-up randomisation). Tasks call ``make_tracking_env_cfg`` and
then change what they need."""

from __future__ import annotations

import functools
import math

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.managers.action_manager import JointPositionActionCfg
from contactmimic.managers.term_cfg import (
    EventTermCfg,
    ObservationGroupCfg,
    ObservationTermCfg,
    RewardTermCfg,
    TerminationTermCfg,
    UniformNoiseCfg,
)
from contactmimic.mdp import events, observations, rewards, terminations
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg as g1_robot_cfg
from contactmimic.sim.contact_sensors import ContactPair
from contactmimic.sim.scene import SceneCfg, robot_model
from contactmimic.sim.simulator import SimCfg
from contactmimic.tasks.tracking.mdp import observations as motion_obs
from contactmimic.tasks.tracking.mdp import rewards as motion_rewards
from contactmimic.tasks.tracking.mdp import terminations as motion_terminations
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommandCfg

CMD = {"command_name": "motion"}


def _noise(x: float) -> UniformNoiseCfg:
    return UniformNoiseCfg(-x, x)


@functools.cache
def robot_collision_bodies() -> tuple[str, ...]:
    """Bodies of the G1 that carry collision geometry, in model order."""
    m = robot_model()
    ids = sorted(
        {
            int(m.geom_bodyid[g])
            for g in range(m.ngeom)
            if m.geom_contype[g] or m.geom_conaffinity[g]
        }
    )
    return tuple(m.body(i).name for i in ids)


def floor_contact_pairs() -> tuple[ContactPair, ...]:
    """One floor-contact pair per robot body with collision geometry that must not touch
    the ground (all but feet and hands)."""
    exempt = set(g1.UNDESIRED_CONTACT_EXEMPT)
    return tuple(
        ContactPair(name=f"{b}/floor", body=b, other="floor")
        for b in robot_collision_bodies()
        if b not in exempt
    )


def beyondmimic_actor_terms() -> dict[str, ObservationTermCfg]:
    """BeyondMimic's actor observation (the keypoint-only baseline's)."""
    return {
        "command": ObservationTermCfg(observations.generated_commands, CMD),
        "motion_anchor_pos_b": ObservationTermCfg(
            motion_obs.motion_anchor_pos_b, CMD, noise=_noise(0.25)
        ),
        "motion_anchor_ori_b": ObservationTermCfg(
            motion_obs.motion_anchor_ori_b, CMD, noise=_noise(0.05)
        ),
        "base_lin_vel": ObservationTermCfg(observations.base_lin_vel, noise=_noise(0.5)),
        "base_ang_vel": ObservationTermCfg(observations.base_ang_vel, noise=_noise(0.2)),
        "joint_pos": ObservationTermCfg(observations.joint_pos_rel, noise=_noise(0.01)),
        "joint_vel": ObservationTermCfg(observations.joint_vel, noise=_noise(0.5)),
        "actions": ObservationTermCfg(observations.last_action),
    }


def paper_actor_terms() -> dict[str, ObservationTermCfg]:
    """The paper's actor observation (appendix A): proprioception and the reference
    keypoints at their clip-world positions in the robot frame, without base linear velocity
    (contact tasks append the label), plus two terms of the authors' released set: the
    reference joint command and the reference anchor orientation."""
    return {
        "command": ObservationTermCfg(observations.generated_commands, CMD),
        "motion_anchor_ori_b": ObservationTermCfg(
            motion_obs.motion_anchor_ori_b, CMD, noise=_noise(0.05)
        ),
        "joint_pos": ObservationTermCfg(observations.joint_pos_rel, noise=_noise(0.01)),
        "joint_vel": ObservationTermCfg(observations.joint_vel, noise=_noise(0.5)),
        "base_ang_vel": ObservationTermCfg(observations.base_ang_vel, noise=_noise(0.2)),
        "projected_gravity": ObservationTermCfg(observations.projected_gravity, noise=_noise(0.05)),
        "keypoints_b": ObservationTermCfg(motion_obs.motion_keypoints_b, CMD, noise=_noise(0.05)),
        "actions": ObservationTermCfg(observations.last_action),
    }


def critic_terms() -> dict[str, ObservationTermCfg]:
    terms = {k: ObservationTermCfg(v.func, v.params) for k, v in beyondmimic_actor_terms().items()}
    terms["body_pos_b"] = ObservationTermCfg(motion_obs.robot_body_pos_b, CMD)
    terms["body_ori_b"] = ObservationTermCfg(motion_obs.robot_body_ori_b, CMD)
    return terms


def make_tracking_env_cfg(
    clip_path: str,
    episode_length_s: float = 10.0,
    actor: str = "beyondmimic",
    joint_reset_range: float = 0.1,
) -> EnvCfg:
    floor_pairs = floor_contact_pairs()
    actor_terms = beyondmimic_actor_terms() if actor == "beyondmimic" else paper_actor_terms()
    return EnvCfg(
        scene=SceneCfg(robot=g1_robot_cfg()),
        sim=SimCfg(decimation=4),
        episode_length_s=episode_length_s,
        contact_pairs=floor_pairs,
        observations={
            "actor": ObservationGroupCfg(actor_terms, enable_corruption=True),
            "critic": ObservationGroupCfg(critic_terms(), enable_corruption=False),
        },
        actions={
            "joint_pos": JointPositionActionCfg(
                joint_names=g1.JOINT_NAMES, scale=g1.ACTION_SCALE)
        },
        commands={
            "motion": MotionCommandCfg(
                clip_path=clip_path,
                anchor_body=g1.ANCHOR_BODY,
                body_names=g1.TRACKED_BODIES,
                pose_range={
                    "x": (-0.05, 0.05),
                    "y": (-0.05, 0.05),
                    "z": (-0.01, 0.01),
                    "roll": (-0.1, 0.1),
                    "pitch": (-0.1, 0.1),
                    "yaw": (-0.2, 0.2),
                },
                velocity_range={
                    "x": (-0.5, 0.5),
                    "y": (-0.5, 0.5),
                    "z": (-0.2, 0.2),
                    "roll": (-0.52, 0.52),
                    "pitch": (-0.52, 0.52),
                    "yaw": (-0.78, 0.78),
                },
                joint_position_range=(-joint_reset_range, joint_reset_range),
            )
        },
        rewards={
            "motion_global_anchor_pos": RewardTermCfg(
                motion_rewards.motion_anchor_position_error_exp, {**CMD, "std": 0.3}, weight=0.5
            ),
            "motion_global_anchor_ori": RewardTermCfg(
                motion_rewards.motion_anchor_orientation_error_exp, {**CMD, "std": 0.4}, weight=0.5
            ),
            "motion_body_pos": RewardTermCfg(
                motion_rewards.motion_body_position_error_exp, {**CMD, "std": 0.3}, weight=1.0
            ),
            "motion_body_ori": RewardTermCfg(
                motion_rewards.motion_body_orientation_error_exp, {**CMD, "std": 0.4}, weight=1.0
            ),
            "motion_body_lin_vel": RewardTermCfg(
                motion_rewards.motion_body_lin_vel_error_exp, {**CMD, "std": 1.0}, weight=1.0
            ),
            "motion_body_ang_vel": RewardTermCfg(
                motion_rewards.motion_body_ang_vel_error_exp, {**CMD, "std": math.pi}, weight=1.0
            ),
            "action_rate_l2": RewardTermCfg(rewards.action_rate_l2, weight=-0.15),
            "joint_limit": RewardTermCfg(rewards.joint_pos_limits, weight=-10.0),
            "undesired_contacts": RewardTermCfg(
                rewards.undesired_contacts,
                {"pair_names": [p.name for p in floor_pairs], "threshold": 1.0},
                weight=-0.1,
            ),
        },
        terminations={
            "time_out": TerminationTermCfg(terminations.time_out, time_out=True),
            "motion_ended": TerminationTermCfg(
                motion_terminations.motion_ended, CMD, time_out=True
            ),
            "anchor_pos": TerminationTermCfg(
                motion_terminations.bad_anchor_height, {**CMD, "threshold": 0.25}
            ),
            "anchor_ori": TerminationTermCfg(
                motion_terminations.bad_anchor_orientation, {**CMD, "threshold": 0.8}
            ),
            "ee_body_pos": TerminationTermCfg(
                motion_terminations.bad_body_height,
                {**CMD, "body_names": g1.END_EFFECTOR_BODIES, "threshold": 0.25},
            ),
        },
        events={
            "physics_material": EventTermCfg(
                events.randomize_geom_friction,
                {"geom_names": None, "static_range": (0.3, 1.6)},
                mode="startup",
            ),
            "torso_com": EventTermCfg(
                events.randomize_body_com,
                {
                    "body_name": "torso_link",
                    "ranges": {"x": (-0.025, 0.025), "y": (-0.05, 0.05), "z": (-0.05, 0.05)},
                },
                mode="startup",
            ),
            "default_joint_pos": EventTermCfg(
                events.randomize_default_joint_pos, {"offset_range": (-0.01, 0.01)}, mode="startup"
            ),
            "push_robot": EventTermCfg(
                events.push_by_setting_velocity,
                {
                    "velocity_range": {
                        "x": (-0.5, 0.5),
                        "y": (-0.5, 0.5),
                        "z": (-0.2, 0.2),
                        "roll": (-0.52, 0.52),
                        "pitch": (-0.52, 0.52),
                        "yaw": (-0.78, 0.78),
                    }
                },
                mode="interval",
                interval_range_s=(1.0, 3.0),
            ),
        },
    )
