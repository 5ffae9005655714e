"""BeyondMimic-style motion command: a reference clip on device, reference-state
initialisation and adaptive (failure-weighted) sampling of start frames by time bins."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_manager import CommandTerm
from contactmimic.managers.step_cache import shared
from contactmimic.managers.term_cfg import CommandTermCfg
from contactmimic.tasks.tracking.mdp.motion_errors import update_error_metrics
from contactmimic.tasks.tracking.mdp.motion_reference import (
    MotionReference,
    check_variants,
    load_motion_clip,
    stack_clips,
)
from contactmimic.tasks.tracking.mdp.reset_noise import check_ranges, range_tensors
from contactmimic.utils.math import (
    quat_apply,
    quat_conj,
    quat_from_euler_xyz,
    quat_mul,
    yaw_quat,
)

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


class MotionCommand(CommandTerm):
    """Tracks a clip: ``command`` is the reference joint position and velocity (58)."""

    def __init__(self, cfg: MotionCommandCfg, env: ManagerBasedRLEnv) -> None:
        super().__init__(cfg, env)
        anchor_body, body_names = cfg.anchor_body, cfg.body_names
        reference = self._reference(cfg, env)
        self.clips = reference.clips
        self.clip = clip = reference.clips[0]
        self.num_frames = clip.num_frames
        self.ref_joint_pos, self.ref_joint_vel = reference.joint_pos, reference.joint_vel
        self.ref_body_pos, self.ref_body_quat = reference.body_pos, reference.body_quat
        self.ref_body_lin_vel = reference.body_lin_vel
        self.ref_body_ang_vel = reference.body_ang_vel
        self.ref_anchor_pos_all = reference.anchor_pos
        self.ref_anchor_quat_all = reference.anchor_quat
        self.ref_root_pos, self.ref_root_quat = reference.root_pos, reference.root_quat
        self.ref_root_lin_vel = reference.root_lin_vel
        self.ref_root_ang_vel = reference.root_ang_vel
        dev = self.device
        self.clip_index = torch.zeros(self.num_envs, dtype=torch.long, device=dev)
        """Per world: which of ``clips`` (0 = the main clip) the reference comes from."""

        self.clip_body_names = tuple(body_names)
        self.body_ids = env.robot.body_ids(list(body_names))
        self.anchor_id = int(env.robot.body_ids([anchor_body])[0])
        self.anchor_index_in_bodies = (
            list(body_names).index(anchor_body) if (anchor_body in body_names) else None
        )

        self.pose_range = dict(cfg.pose_range)
        self.velocity_range = dict(cfg.velocity_range)
        self.joint_position_range = cfg.joint_position_range

        n = self.num_envs
        self.time_steps = torch.zeros(n, dtype=torch.long, device=dev)
        """Per world: the reference time step. Written only by the command's own methods;
        code that writes it (or ``clip_index``) directly calls ``refresh_frame()`` after."""
        self._frame = torch.zeros(n, dtype=torch.long, device=dev)
        frames_per_bin = max(1, round(cfg.bin_duration_s * clip.fps))
        self.num_bins = max(1, -(-(self.num_frames - 1) // frames_per_bin))
        self.bin_failed_count = torch.zeros(self.num_bins, device=dev)
        self.adaptive_alpha = cfg.adaptive_alpha
        self.adaptive_uniform_ratio = cfg.adaptive_uniform_ratio
        k = torch.tensor([cfg.adaptive_lambda**i for i in range(cfg.adaptive_kernel_size)],
                         device=dev)
        self.kernel = k / k.sum()

        self.body_pos_relative_w = torch.zeros(n, len(body_names), 3, device=dev)
        self.body_quat_relative_w = torch.zeros(n, len(body_names), 4, device=dev)
        for key in (
            "error_anchor_pos",
            "error_anchor_rot",
            "error_body_pos",
            "error_body_rot",
            "error_joint_pos",
            "error_joint_vel",
            "sampling_entropy",
            "sampling_top1_bin",
        ):
            self.metrics[key] = torch.zeros(n, device=dev)
        self.metrics_set_by_resample.update(("sampling_entropy", "sampling_top1_bin"))

    def _reference(self, cfg: MotionCommandCfg, env: ManagerBasedRLEnv) -> MotionReference:
        """The clip and its variants (``extra_clip_paths``) stacked along time."""
        clip = load_motion_clip(cfg.clip_path, env)
        extra = [load_motion_clip(p, env) for p in cfg.extra_clip_paths]
        check_variants(clip, cfg.clip_path, extra, cfg.extra_clip_paths)
        return stack_clips([clip, *extra], cfg.body_names, cfg.anchor_body,
                           env.cfg.robot.root_body, self.device)

    # ---------------------------------------------------------------- reset noise
    @property
    def pose_range(self) -> dict[str, tuple[float, float]]:
        """Root pose noise at reset per axis (x, y, z, roll, pitch, yaw)."""
        return self._pose_range

    @pose_range.setter
    def pose_range(self, ranges: dict[str, tuple[float, float]]) -> None:
        self._pose_range = dict(ranges)
        self._pose_lo, self._pose_hi = range_tensors(self._pose_range, self.device)

    @property
    def velocity_range(self) -> dict[str, tuple[float, float]]:
        """Root velocity noise at reset per axis (x, y, z, roll, pitch, yaw)."""
        return self._velocity_range

    @velocity_range.setter
    def velocity_range(self, ranges: dict[str, tuple[float, float]]) -> None:
        self._velocity_range = dict(ranges)
        self._vel_lo, self._vel_hi = range_tensors(self._velocity_range, self.device)

    # ---------------------------------------------------------------- reference
    @property
    def command(self) -> torch.Tensor:
        return torch.cat((self.joint_pos, self.joint_vel), dim=-1)

    @property
    def frame(self) -> torch.Tensor:
        """Per world: the row of the stacked reference arrays (clip and time step), kept
        in a buffer that ``refresh_frame`` updates whenever the time step or clip changes
        (every reference read uses it: one gather each, no index arithmetic)."""
        return self._frame

    def refresh_frame(self) -> None:
        """Recompute ``frame`` from ``time_steps`` and ``clip_index`` (in place)."""
        torch.add(self.time_steps, self.clip_index, alpha=self.num_frames, out=self._frame)

    @property
    def joint_pos(self) -> torch.Tensor:
        return shared(self, "joint_pos", lambda: self.ref_joint_pos[self.frame])

    @property
    def joint_vel(self) -> torch.Tensor:
        return shared(self, "joint_vel", lambda: self.ref_joint_vel[self.frame])

    @property
    def anchor_pos_w(self) -> torch.Tensor:
        return shared(self, "anchor_pos_w", lambda: self.ref_anchor_pos_all[self.frame])

    @property
    def anchor_quat_w(self) -> torch.Tensor:
        return shared(self, "anchor_quat_w", lambda: self.ref_anchor_quat_all[self.frame])

    @property
    def body_pos_w(self) -> torch.Tensor:
        return shared(self, "body_pos_w", lambda: self.ref_body_pos[self.frame])

    @property
    def body_quat_w(self) -> torch.Tensor:
        return shared(self, "body_quat_w", lambda: self.ref_body_quat[self.frame])

    @property
    def body_lin_vel_w(self) -> torch.Tensor:
        return shared(self, "body_lin_vel_w", lambda: self.ref_body_lin_vel[self.frame])

    @property
    def body_ang_vel_w(self) -> torch.Tensor:
        return shared(self, "body_ang_vel_w", lambda: self.ref_body_ang_vel[self.frame])

    # ---------------------------------------------------------------- robot side
    @property
    def robot_anchor_pos_w(self) -> torch.Tensor:
        return self.env.robot.body_pos_w(self.anchor_id)

    @property
    def robot_anchor_quat_w(self) -> torch.Tensor:
        return self.env.robot.body_quat_w(self.anchor_id)

    @property
    def robot_body_pos_w(self) -> torch.Tensor:
        return shared(self, "robot_body_pos_w", lambda: self.env.robot.body_pos_w(self.body_ids))

    @property
    def robot_body_quat_w(self) -> torch.Tensor:
        return shared(self, "robot_body_quat_w", lambda: self.env.robot.body_quat_w(self.body_ids))

    @property
    def robot_body_lin_vel_w(self) -> torch.Tensor:
        return shared(self, "robot_body_lin_vel_w",
                      lambda: self.env.robot.body_lin_vel_w(self.body_ids))

    @property
    def robot_body_ang_vel_w(self) -> torch.Tensor:
        return shared(self, "robot_body_ang_vel_w",
                      lambda: self.env.robot.body_ang_vel_w(self.body_ids))

    @property
    def at_end(self) -> torch.Tensor:
        """True where the reference has reached its last frame."""
        return self.time_steps >= self.num_frames - 1

    # ---------------------------------------------------------------- updates
    def reference_around_robot(self, frame: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The reference bodies of rows ``frame`` (N,) of the stacked arrays re-expressed
        around the robot as it is now: xy from the robot anchor, z from the reference
        anchor, rotated by the heading difference only. Returns positions (N, bodies, 3) and
        orientations (N, bodies, 4)."""
        ref_anchor_pos = self.ref_anchor_pos_all[frame][:, None]
        ref_anchor_quat = self.ref_anchor_quat_all[frame][:, None]
        robot_anchor_pos = self.robot_anchor_pos_w[:, None]
        robot_anchor_quat = self.robot_anchor_quat_w[:, None]
        delta_pos = torch.cat((robot_anchor_pos[..., :2], ref_anchor_pos[..., 2:]), dim=-1)
        delta_ori = yaw_quat(quat_mul(robot_anchor_quat, quat_conj(ref_anchor_quat)))
        nb = self.ref_body_pos.shape[1]
        delta_ori = delta_ori.expand(-1, nb, -1)
        pos = delta_pos + quat_apply(delta_ori, self.ref_body_pos[frame] - ref_anchor_pos)
        return pos, quat_mul(delta_ori, self.ref_body_quat[frame])

    def _refresh_relative(self) -> None:
        """``body_pos_relative_w`` / ``body_quat_relative_w`` of the current frame."""
        pos, quat = self.reference_around_robot(self.frame)
        self.body_pos_relative_w.copy_(pos)
        self.body_quat_relative_w.copy_(quat)

    def _update(self) -> None:
        """Advance the reference by one frame; the robot-relative reference follows in
        ``post_reset`` (the env step runs its masked reset right after)."""
        self.time_steps.copy_(torch.clamp(self.time_steps + 1, max=self.num_frames - 1))
        self.refresh_frame()

    def refresh_state(self) -> None:
        """After the physics: re-express the reference the policy was given around the
        robot's new pose (what rewards and terminations compare) and log the errors."""
        self._refresh_relative()
        update_error_metrics(self)

    def _sampling_probabilities(self) -> torch.Tensor:
        p = self.bin_failed_count + self.adaptive_uniform_ratio / self.num_bins
        if self.kernel.numel() > 1:  # spread a bin's failures to the bins before it:
            # p'[i] = sum_j kernel[j] * p[i + j] (conv1d is a cross-correlation)
            padded = torch.nn.functional.pad(
                p[None, None], (0, self.kernel.numel() - 1), mode="replicate"
            )
            p = torch.nn.functional.conv1d(padded, self.kernel[None, None]).view(-1)
        return p / p.sum()

    def _resample(self, env_mask: torch.Tensor) -> None:
        dev, n = self.device, self.num_envs
        # Adaptive sampling statistics: failures (not time-outs) per bin of the failing frame.
        failed = env_mask & self.env.termination_manager.terminated
        frames_per_bin = (self.num_frames - 1) / self.num_bins
        fail_bins = (self.time_steps.float() / frames_per_bin).long().clamp(max=self.num_bins - 1)
        current = torch.zeros(self.num_bins, device=dev).scatter_add_(0, fail_bins, failed.float())
        self.bin_failed_count.mul_(1.0 - self.adaptive_alpha).add_(self.adaptive_alpha * current)

        # Inverse-CDF sampling of bins (capturable in a CUDA graph, unlike multinomial).
        probs = self._sampling_probabilities()
        cdf = probs.cumsum(0)
        u = torch.rand(n, device=dev) * cdf[-1]
        bins = torch.searchsorted(cdf, u).clamp(max=self.num_bins - 1)
        frame = ((bins.float() + torch.rand(n, device=dev)) * frames_per_bin).long()
        frame = self._start_frames(frame.clamp(max=self.num_frames - 2))
        torch.where(env_mask, frame, self.time_steps, out=self.time_steps)
        self.refresh_frame()
        entropy = -(probs * (probs + 1e-12).log()).sum() / math.log(max(self.num_bins, 2))
        self.metrics["sampling_entropy"].copy_(entropy.expand(n))
        self.metrics["sampling_top1_bin"].copy_((probs.argmax().float() / self.num_bins).expand(n))

        self._write_reference_state(env_mask)

    def _start_frames(self, frames: torch.Tensor) -> torch.Tensor:
        """The start frames of the resetting worlds from the sampled ``frames`` (N,);
        subclasses override it to start some worlds elsewhere."""
        return frames

    def _write_reference_state(self, env_mask: torch.Tensor) -> None:
        """Reference state of the sampled frame plus the configured noise."""
        n, dev = self.num_envs, self.device
        ts = self.frame

        pose = self._pose_lo + torch.rand(n, 6, device=dev) * (self._pose_hi - self._pose_lo)
        vel = self._vel_lo + torch.rand(n, 6, device=dev) * (self._vel_hi - self._vel_lo)
        root_pos = self.ref_root_pos[ts] + pose[:, :3]
        dq = quat_from_euler_xyz(pose[:, 3], pose[:, 4], pose[:, 5])
        root_quat = quat_mul(dq, self.ref_root_quat[ts])
        lin = self.ref_root_lin_vel[ts] + vel[:, :3]
        ang = self.ref_root_ang_vel[ts] + vel[:, 3:]
        lo, hi = self.joint_position_range
        joint_pos = (
            self.ref_joint_pos[ts] + torch.rand_like(self.ref_joint_pos[ts]) * (hi - lo) + lo
        )
        limits = self.env.soft_joint_limits
        joint_pos = torch.clamp(joint_pos, limits[:, 0], limits[:, 1])
        robot = self.env.robot
        robot.write_root_state(env_mask, root_pos, root_quat, lin, ang)
        robot.write_joint_state(env_mask, joint_pos, self.ref_joint_vel[ts])

    def write_reference_state_without_noise(self, env_mask: torch.Tensor) -> None:
        """The reference state of the current frame exactly, joints within the soft limits
        (no draw: a start whose noisy state cannot be used)."""
        ts = self.frame
        limits = self.env.soft_joint_limits
        joint_pos = torch.clamp(self.ref_joint_pos[ts], limits[:, 0], limits[:, 1])
        robot = self.env.robot
        robot.write_root_state(env_mask, self.ref_root_pos[ts], self.ref_root_quat[ts],
                               self.ref_root_lin_vel[ts], self.ref_root_ang_vel[ts])
        robot.write_joint_state(env_mask, joint_pos, self.ref_joint_vel[ts])

    def start_at(self, env_mask: torch.Tensor, frame: int = 0) -> None:
        """Put the worlds in ``env_mask`` exactly on the reference at ``frame`` of the
        trajectory they follow (no reset noise: evaluation and the viewer's restart). The
        caller then refreshes kinematics (``env.refresh_after_state_write``)."""
        self.time_steps.copy_(torch.where(env_mask, frame, self.time_steps))
        self.refresh_frame()
        saved = self.pose_range, self.velocity_range, self.joint_position_range
        self.pose_range, self.velocity_range, self.joint_position_range = {}, {}, (0.0, 0.0)
        try:
            self._write_reference_state(env_mask)
        finally:
            self.pose_range, self.velocity_range, self.joint_position_range = saved

    def post_reset(self) -> None:
        """Recompute the robot-relative reference once the reset states are in the sim."""
        self._refresh_relative()

    def sampling_state(self) -> dict[str, torch.Tensor]:
        """The adaptive start sampling's failure counts per clip bin."""
        return {"bin_failed_count": self.bin_failed_count}


@dataclass(kw_only=True)
class MotionCommandCfg(CommandTermCfg):
    """``MotionCommand``: the clip, the tracked bodies, reset noise and adaptive sampling
    (BeyondMimic's settings by default)."""

    class_type: type[CommandTerm] = MotionCommand
    clip_path: str
    """The clip (``data/humoto_clips/<stem>.npz``: relative to the working directory or the
    repository, or absolute)."""
    anchor_body: str
    """The body the reference is expressed around (``torso_link``)."""
    body_names: Sequence[str]
    """The tracked bodies (keypoints), in observation order."""
    pose_range: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Root pose noise at reset per axis (x, y, z m; roll, pitch, yaw rad)."""
    velocity_range: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Root velocity noise at reset per axis."""
    joint_position_range: tuple[float, float] = (-0.1, 0.1)
    """Joint position noise at reset (rad)."""
    bin_duration_s: float = 1.0
    """Adaptive sampling: the clip is cut in bins of this length."""
    adaptive_alpha: float = 0.001
    adaptive_uniform_ratio: float = 0.1
    adaptive_kernel_size: int = 1
    adaptive_lambda: float = 0.8
    extra_clip_paths: Sequence[str] = ()
    """Variants of the same keypoint track stacked after the clip (the far clips)."""

    def validate(self) -> None:
        check_ranges("pose_range", self.pose_range)
        check_ranges("velocity_range", self.velocity_range)
        lo, hi = self.joint_position_range
        if lo > hi:
            raise ContactMimicError(
                f"MotionCommandCfg.joint_position_range is ({lo}, {hi}); give (low, high)")
        if self.bin_duration_s <= 0:
            raise ContactMimicError(
                f"MotionCommandCfg.bin_duration_s is {self.bin_duration_s}; give a positive time")
        if not 0.0 <= self.adaptive_alpha <= 1.0 or not self.adaptive_uniform_ratio >= 0.0:
            raise ContactMimicError(
                "MotionCommandCfg.adaptive_alpha must be in [0, 1] and adaptive_uniform_ratio "
                f">= 0 (got {self.adaptive_alpha}, {self.adaptive_uniform_ratio})")
        if self.adaptive_kernel_size < 1:
            raise ContactMimicError(
                f"MotionCommandCfg.adaptive_kernel_size is {self.adaptive_kernel_size}; give 1+")
        if not self.body_names:
            raise ContactMimicError("MotionCommandCfg.body_names is empty; name the tracked bodies")
