"""Observation terms of the reference that a robot without motion capture can compute: the
anchor's orientation from its IMU and encoders, with the heading (yaw) taken relative to the
episode's start, robot and reference each against their own (``-Onboard`` tasks,
docs/deploy.md). Neither reads the anchor's world position.

With ``y_r``, ``y_ref`` the headings of the robot anchor and of the reference anchor at the
episode's first observation, ``q_r' = y_r^-1 q_A`` and ``q_ref' = y_ref^-1 q_ref_anchor``:

- ``OnboardAnchorOri``: the first two columns of ``R(q_r'^-1 q_ref')``;
- ``OnboardKeypoints``: per keypoint, ``R(q_r')^T R(y_ref)^T (p_ref_body - p_ref_anchor)``,
  the reference's posture about its own anchor, turned into the robot anchor's frame.

Both keep the start headings per world (a class term: ``reset`` marks a world's next
observation as its episode's first; the value is kept on the device, nothing waits on the
host)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import torch

from contactmimic.managers.base import ManagerTermBase
from contactmimic.managers.term_cfg import TermCfg
from contactmimic.mdp.deploy_terms import deploy_observation
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand
from contactmimic.utils.math import (
    matrix_first_two_columns,
    quat_apply_inverse,
    quat_conj,
    quat_mul,
    yaw_quat,
)

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class _StartHeading(ManagerTermBase):
    """The headings of the robot anchor and the reference anchor at each world's first
    observation of its episode."""

    def __init__(self, cfg: TermCfg, env: ManagerBasedRLEnv) -> None:
        super().__init__(cfg, env)
        n, dev = env.num_envs, env.device
        self.robot_yaw = torch.zeros(n, 4, device=dev)
        self.ref_yaw = torch.zeros(n, 4, device=dev)
        self.robot_yaw[:, 0] = 1.0
        self.ref_yaw[:, 0] = 1.0
        self.pending = torch.ones(n, dtype=torch.bool, device=dev)

    def reset(self, env_mask: torch.Tensor) -> None:
        self.pending |= env_mask

    def frames(self, cmd: MotionCommand) -> tuple[torch.Tensor, torch.Tensor]:
        """``q_r'`` and ``q_ref'``: the anchors' orientations with the start headings taken
        off (recording them for the worlds whose episode just began)."""
        q_robot, q_ref = cmd.robot_anchor_quat_w, cmd.anchor_quat_w
        first = self.pending[:, None]
        self.robot_yaw.copy_(torch.where(first, yaw_quat(q_robot), self.robot_yaw))
        self.ref_yaw.copy_(torch.where(first, yaw_quat(q_ref), self.ref_yaw))
        self.pending.zero_()
        return (quat_mul(quat_conj(self.robot_yaw), q_robot),
                quat_mul(quat_conj(self.ref_yaw), q_ref))


@deploy_observation("reference_anchor_ori_start_b")
class OnboardAnchorOri(_StartHeading):
    """(N, 6) the reference anchor's orientation in the robot anchor frame, each heading
    relative to its episode start."""

    def __call__(self, env: ManagerBasedRLEnv, **params: Any) -> torch.Tensor:  # Any: term params
        robot, ref = self.frames(cast(MotionCommand,
                                      env.command_manager.get_term(params["command_name"])))
        return matrix_first_two_columns(quat_mul(quat_conj(robot), ref))


@deploy_observation("reference_keypoints_anchor_b")
class OnboardKeypoints(_StartHeading):
    """(N, 3 * bodies) the reference keypoints about the reference anchor, turned into the
    robot anchor frame through its measured orientation (heading relative to the start)."""

    def __call__(self, env: ManagerBasedRLEnv, **params: Any) -> torch.Tensor:  # Any: term params
        cmd = cast(MotionCommand, env.command_manager.get_term(params["command_name"]))
        robot, _ = self.frames(cmd)
        rel = cmd.body_pos_w - cmd.anchor_pos_w[:, None]
        nb = rel.shape[1]
        rel = quat_apply_inverse(self.ref_yaw[:, None].expand(-1, nb, -1), rel)
        out = quat_apply_inverse(robot[:, None].expand(-1, nb, -1), rel)
        return out.reshape(env.num_envs, -1)
