"""Observation terms of the tracking family ``f(env, **params) -> (num_envs, k)``: the
reference of the motion command (``motion_command.py``) and the tracked robot bodies, in
the robot anchor frame."""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import torch

from contactmimic.managers.step_cache import shared
from contactmimic.mdp.deploy_terms import deploy_observation
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand
from contactmimic.utils.math import (
    matrix_apply_inverse,
    matrix_first_two_columns,
    quat_conj,
    quat_mul,
    quat_to_matrix,
    subtract_frame,
)

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def _motion(env: ManagerBasedRLEnv, command_name: str) -> MotionCommand:
    return cast(MotionCommand, env.command_manager.get_term(command_name))


# shared by several terms of a step (``step_cache.py``) --------------------------
def reference_anchor_b(cmd: MotionCommand) -> tuple[torch.Tensor, torch.Tensor]:
    """The reference anchor's pose (position, quaternion) in the robot anchor frame."""
    return shared(cmd, "reference_anchor_b", lambda: subtract_frame(
        cmd.robot_anchor_pos_w, cmd.robot_anchor_quat_w, cmd.anchor_pos_w, cmd.anchor_quat_w))


def anchor_matrices(cmd: MotionCommand) -> torch.Tensor:
    """(N, bodies, 3, 3) the robot anchor's rotation matrix, once per tracked body."""
    nb = cmd.body_ids.numel()
    return shared(cmd, "anchor_matrices", lambda: quat_to_matrix(
        cmd.robot_anchor_quat_w[:, None].expand(-1, nb, -1)))


def robot_bodies_b(cmd: MotionCommand) -> tuple[torch.Tensor, torch.Tensor]:
    """The tracked robot bodies' poses (N, bodies, 3) and (N, bodies, 4) in the robot
    anchor frame (``subtract_frame``'s operations)."""
    def build() -> tuple[torch.Tensor, torch.Tensor]:
        nb = cmd.body_ids.numel()
        rel = cmd.robot_body_pos_w - cmd.robot_anchor_pos_w[:, None].expand(-1, nb, -1)
        q = cmd.robot_anchor_quat_w[:, None].expand(-1, nb, -1)
        return (matrix_apply_inverse(anchor_matrices(cmd), rel),
                quat_mul(quat_conj(q), cmd.robot_body_quat_w))

    return shared(cmd, "robot_bodies_b", build)


# reference --------------------------------------------------------------------
@deploy_observation("reference_anchor_pos_b")
def motion_anchor_pos_b(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """Reference anchor position in the robot anchor frame."""
    return reference_anchor_b(_motion(env, command_name))[0]


@deploy_observation("reference_anchor_ori_b")
def motion_anchor_ori_b(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """Reference anchor orientation in the robot anchor frame (2 rotation-matrix columns)."""
    return matrix_first_two_columns(reference_anchor_b(_motion(env, command_name))[1])


@deploy_observation("reference_keypoints_b")
def motion_keypoints_b(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """Reference keypoints (tracked body positions) where the clip puts them in the world,
    in the robot anchor frame: the paper's keypoint targets, (N, 3 * bodies). A robot that
    is 10 cm beside its reference sees every keypoint 10 cm away, so it knows where the
    chair or table of the clip is relative to itself."""
    cmd = _motion(env, command_name)
    rel = cmd.body_pos_w - cmd.robot_anchor_pos_w[:, None]
    return matrix_apply_inverse(anchor_matrices(cmd), rel).reshape(env.num_envs, -1)


@deploy_observation("reference_keypoints_relative_b")
def motion_keypoints_relative_b(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """Reference keypoints re-expressed around the robot (xy and heading of the robot
    anchor, as the tracking rewards compare them) in the robot anchor frame, (N, 3 * bodies).
    They carry the reference's posture but not the robot's offset from the reference."""
    cmd = _motion(env, command_name)
    rel = cmd.body_pos_relative_w - cmd.robot_anchor_pos_w[:, None]
    return matrix_apply_inverse(anchor_matrices(cmd), rel).reshape(env.num_envs, -1)


# privileged -------------------------------------------------------------------
def robot_body_pos_b(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """Tracked robot body positions in the robot anchor frame, (N, 3 * bodies)."""
    return robot_bodies_b(_motion(env, command_name))[0].reshape(env.num_envs, -1)


def robot_body_ori_b(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """Tracked robot body orientations in the anchor frame, 2 matrix columns each."""
    quat = robot_bodies_b(_motion(env, command_name))[1]
    return matrix_first_two_columns(quat).reshape(env.num_envs, -1)
