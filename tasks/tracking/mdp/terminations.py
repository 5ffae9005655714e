"""Termination terms of the tracking family ``f(env, **params) -> (num_envs,) bool``: the
clip's end (a time-out) and the robot off its reference (``motion_command.py``) by more than
a threshold (failures, which the deploy contract carries as ``failure``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

import torch

from contactmimic.mdp.deploy_terms import deploy_failure
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand
from contactmimic.tasks.tracking.mdp.motion_errors import anchor_pos_diff, body_pos_diff
from contactmimic.utils.math import quat_apply_inverse

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def _motion(env: ManagerBasedRLEnv, command_name: str) -> MotionCommand:
    return cast(MotionCommand, env.command_manager.get_term(command_name))


def motion_ended(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """The reference clip reached its last frame (a time-out, not a failure)."""
    return _motion(env, command_name).at_end


@deploy_failure(lambda p: {"anchor_height_m": float(p["threshold"])})
def bad_anchor_height(env: ManagerBasedRLEnv, command_name: str, threshold: float) -> torch.Tensor:
    cmd = _motion(env, command_name)
    return anchor_pos_diff(cmd)[:, 2].abs() > threshold


@deploy_failure(lambda p: {"anchor_gravity_z": float(p["threshold"])})
def bad_anchor_orientation(
    env: ManagerBasedRLEnv, command_name: str, threshold: float,
) -> torch.Tensor:
    """Difference of the z component of gravity projected into reference and robot anchor."""
    cmd = _motion(env, command_name)
    g = env.robot.gravity_w
    ref = quat_apply_inverse(cmd.anchor_quat_w, g)
    robot = quat_apply_inverse(cmd.robot_anchor_quat_w, g)
    return (ref[:, 2] - robot[:, 2]).abs() > threshold


@deploy_failure(lambda p: {"body_height_m": float(p["threshold"]),
                           "body_height_bodies": list(p["body_names"])})
def bad_body_height(
    env: ManagerBasedRLEnv, command_name: str, body_names: Sequence[str], threshold: float
) -> torch.Tensor:
    """Any listed tracked body (end effectors) off its reference height by > threshold."""
    cmd = _motion(env, command_name)
    idx = env.constant(
        ("tracked_index", tuple(body_names)),
        lambda: torch.tensor([cmd.clip_body_names.index(b) for b in body_names], device=env.device),
    )
    err = body_pos_diff(cmd)[:, idx, 2].abs()
    return (err > threshold).any(-1)
