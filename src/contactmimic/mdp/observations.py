"""Observation terms ``f(env, **params) -> (num_envs, k)`` of any task: the robot's
proprioception, the last action and a command term's vector."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from contactmimic.mdp.deploy_terms import deploy_observation

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


# proprioception ---------------------------------------------------------------
@deploy_observation("base_lin_vel_b")
def base_lin_vel(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.robot.root_lin_vel_b


@deploy_observation("base_ang_vel_b")
def base_ang_vel(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.robot.root_ang_vel_b


@deploy_observation("projected_gravity_b")
def projected_gravity(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.robot.projected_gravity_b


@deploy_observation("joint_pos_rel")
def joint_pos_rel(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.robot.joint_pos - env.default_joint_pos


@deploy_observation("joint_pos")
def joint_pos(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.robot.joint_pos


@deploy_observation("joint_vel")
def joint_vel(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.robot.joint_vel


@deploy_observation("last_action")
def last_action(env: ManagerBasedRLEnv) -> torch.Tensor:
    return env.action_manager.action


# reference --------------------------------------------------------------------
@deploy_observation("reference_joint_command")
def generated_commands(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """The command term's vector (motion: reference joint positions and velocities)."""
    return env.command_manager.get_command(command_name)
