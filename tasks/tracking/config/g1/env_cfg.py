"""The BeyondMimic keypoint-tracking recipe for the G1 (facts: rewards, observations,
terminations, pushes, start-up randomisation), one function per manager's terms. The robot's
numbers (action scale, anchor, tracked and end-effector bodies) come from the ``RobotCfg``
the recipe puts in the scene. Tasks call ``make_tracking_env_cfg`` and then change what they
need."""

from __future__ import annotations

import math

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.managers.action_manager import JointPositionActionCfg
from contactmimic.managers.term_cfg import (
    ActionTermCfg,
    CommandTermCfg,
    EventTermCfg,
    ObservationGroupCfg,
    ObservationTermCfg,
    RewardTermCfg,
    TerminationTermCfg,
    UniformNoiseCfg,
)
from contactmimic.mdp import events, observations, rewards, terminations
from contactmimic.robots.g1 import robot_cfg as g1_robot_cfg
from contactmimic.sim.contact_sensors import ContactPair, ContactSensorCfg
from contactmimic.sim.robot import RobotCfg, robot_model
from contactmimic.sim.scene import SceneCfg
from contactmimic.sim.simulator import SimCfg
from contactmimic.tasks.tracking.mdp import observations as motion_obs
from contactmimic.tasks.tracking.mdp import rewards as motion_rewards
from contactmimic.tasks.tracking.mdp import terminations as motion_terminations
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommandCfg

CMD = {"command_name": "motion"}

FLOOR_SENSOR = "floor_contacts"
"""The scene's contact sensor of the bodies that must not touch the ground."""

def _noise(x: float) -> UniformNoiseCfg:
    return UniformNoiseCfg(-x, x)


def robot_collision_bodies(robot: RobotCfg) -> tuple[str, ...]:
    """Bodies of the robot that carry collision geometry, in model order."""
    m = robot_model(robot)
    ids = sorted(
        {
            int(m.geom_bodyid[g])
            for g in range(m.ngeom)
            if m.geom_contype[g] or m.geom_conaffinity[g]
        }
    )
    return tuple(m.body(i).name for i in ids)


def floor_contact_pairs(robot: RobotCfg) -> tuple[ContactPair, ...]:
    """One floor-contact pair per robot body with collision geometry that must not touch
    the ground (all but ``RobotCfg.undesired_contact_exempt``: feet and hands)."""
    exempt = set(robot.undesired_contact_exempt)
    return tuple(
        ContactPair(name=f"{b}/floor", body=b, other="floor")
        for b in robot_collision_bodies(robot)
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


_ROOT_VELOCITY_RANGE = {
    "x": (-0.5, 0.5),
    "y": (-0.5, 0.5),
    "z": (-0.2, 0.2),
    "roll": (-0.52, 0.52),
    "pitch": (-0.52, 0.52),
    "yaw": (-0.78, 0.78),
}
"""Root velocity of a reset (about the reference's) and of a push: the same ranges."""


def tracking_observations(actor: str = "beyondmimic") -> dict[str, ObservationGroupCfg]:
    """The actor (``beyondmimic`` or ``paper``, with corruption) and the critic groups."""
    actor_terms = beyondmimic_actor_terms() if actor == "beyondmimic" else paper_actor_terms()
    return {
        "actor": ObservationGroupCfg(actor_terms, enable_corruption=True),
        "critic": ObservationGroupCfg(critic_terms(), enable_corruption=False),
    }


def tracking_actions(robot: RobotCfg) -> dict[str, ActionTermCfg]:
    """Joint-position targets about the default pose, scaled per joint."""
    return {
        "joint_pos": JointPositionActionCfg(
            joint_names=robot.joint_names, scale=robot.action_scale)
    }


def tracking_commands(
    robot: RobotCfg, clip_path: str, joint_reset_range: float
) -> dict[str, CommandTermCfg]:
    """The motion command: the clip's reference at the robot's anchor and tracked bodies,
    with the randomised start (pose, root velocity, joint offsets up to
    ``joint_reset_range``)."""
    return {
        "motion": MotionCommandCfg(
            clip_path=clip_path,
            anchor_body=robot.anchor_body,
            body_names=robot.tracked_bodies,
            pose_range={
                "x": (-0.05, 0.05),
                "y": (-0.05, 0.05),
                "z": (-0.01, 0.01),
                "roll": (-0.1, 0.1),
                "pitch": (-0.1, 0.1),
                "yaw": (-0.2, 0.2),
            },
            velocity_range=dict(_ROOT_VELOCITY_RANGE),
            joint_position_range=(-joint_reset_range, joint_reset_range),
        )
    }


def tracking_rewards() -> dict[str, RewardTermCfg]:
    """The tracking rewards, the action-rate and joint-limit penalties and the penalty of
    the floor contacts (the scene's ``FLOOR_SENSOR``)."""
    return {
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
            {"sensor": FLOOR_SENSOR, "threshold": 1.0},
            weight=-0.1,
        ),
    }


def tracking_terminations(robot: RobotCfg) -> dict[str, TerminationTermCfg]:
    """Time-outs (episode length, end of the clip) and failures: the anchor's height or
    orientation, or an end effector's height, too far from the reference."""
    return {
        "time_out": TerminationTermCfg(terminations.time_out, time_out=True),
        "motion_ended": TerminationTermCfg(motion_terminations.motion_ended, CMD, time_out=True),
        "anchor_pos": TerminationTermCfg(
            motion_terminations.bad_anchor_height, {**CMD, "threshold": 0.25}
        ),
        "anchor_ori": TerminationTermCfg(
            motion_terminations.bad_anchor_orientation, {**CMD, "threshold": 0.8}
        ),
        "ee_body_pos": TerminationTermCfg(
            motion_terminations.bad_body_height,
            {**CMD, "body_names": robot.end_effector_bodies, "threshold": 0.25},
        ),
    }


def tracking_events() -> dict[str, EventTermCfg]:
    """Start-up randomisation (friction, torso CoM, default pose) and the pushes."""
    return {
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
            {"velocity_range": dict(_ROOT_VELOCITY_RANGE)},
            mode="interval",
            interval_range_s=(1.0, 3.0),
        ),
    }


def make_tracking_env_cfg(
    clip_path: str,
    episode_length_s: float = 10.0,
    actor: str = "beyondmimic",
    joint_reset_range: float = 0.1,
) -> EnvCfg:
    """The G1 tracking ``clip_path`` (the actor: ``beyondmimic`` or ``paper``)."""
    robot = g1_robot_cfg()
    return EnvCfg(
        scene=SceneCfg(
            robot=robot, sensors={FLOOR_SENSOR: ContactSensorCfg(floor_contact_pairs(robot))}),
        sim=SimCfg(decimation=4),
        episode_length_s=episode_length_s,
        observations=tracking_observations(actor),
        actions=tracking_actions(robot),
        commands=tracking_commands(robot, clip_path, joint_reset_range),
        rewards=tracking_rewards(),
        terminations=tracking_terminations(robot),
        events=tracking_events(),
    )
