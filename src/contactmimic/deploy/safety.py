"""What stands between a policy and the G1's motors (``cm-deploy --dds``, docs/deploy.md):
the phases of a run (damping, a ramp to the reference's first pose, the policy, damping
again) and the clamps every command passes: the joint positions inside the robot's soft
limits and the PD torque inside the motor's limit. The limits are the robot config's:
``robots/g1/constants.py`` (effort, damping) and the joint ranges of its MJCF times
``RobotCfg.soft_joint_limit_factor`` (read here without torch: the test checks they are
``robot_cfg()``'s)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from contactmimic.deploy.contract import PolicyContract
from contactmimic.errors import ContactMimicError

JOINT_LIMIT_FACTOR = 0.9
"""``RobotCfg.soft_joint_limit_factor`` of the G1 (the share of each joint's range used)."""


@dataclass(frozen=True)
class SafetyCfg:
    """Phases and limits of a run on the robot."""

    joint_pos_limits: np.ndarray
    """(J, 2) soft joint limits (rad): every target is clamped inside."""
    effort: np.ndarray
    """(J,) motor torque limits (N m): the PD torque of every target stays inside."""
    damping_kd: np.ndarray
    """(J,) damping of the damping mode (N m s / rad; kp 0)."""
    damping_s: float = 1.0
    """Damping first, before anything moves."""
    ramp_s: float = 3.0
    """Then from the measured pose to the reference's first pose (smoothstep)."""
    state_timeout_s: float = 0.1
    """No low state for this long: damping, and the run stops."""
    stop_damping_s: float = 0.5
    """Damping commands sent at the end of a run (stop key, end, error)."""

    def __post_init__(self) -> None:
        for name in ("damping_s", "ramp_s", "state_timeout_s", "stop_damping_s"):
            if getattr(self, name) < 0:
                raise ContactMimicError(f"safety: {name} is negative; give 0 or more seconds")

    def clamp(self, target: np.ndarray, q: np.ndarray, dq: np.ndarray, kp: np.ndarray,
              kd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``target`` inside the soft joint limits and such that ``kp (q* - q) - kd dq``
        stays within the effort; returns it and the mask of the joints it changed."""
        lo = q + (-self.effort + kd * dq) / kp
        hi = q + (self.effort + kd * dq) / kp
        out = np.clip(np.clip(target, lo, hi), self.joint_pos_limits[:, 0],
                      self.joint_pos_limits[:, 1])
        return out, np.abs(out - target) > 1e-12


def ramp(q_start: np.ndarray, q_end: np.ndarray, t: float, duration: float) -> np.ndarray:
    """Smoothstep from ``q_start`` (t = 0) to ``q_end`` (t >= duration)."""
    s = 1.0 if duration <= 0 else min(max(t / duration, 0.0), 1.0)
    s = s * s * (3.0 - 2.0 * s)
    return q_start + s * (q_end - q_start)


def g1_safety(contract: PolicyContract, **phases: float) -> SafetyCfg:
    """The G1's limits for the joints of ``contract`` (in its order), with ``phases``
    (``damping_s``, ``ramp_s``, ...) overriding the defaults."""
    from contactmimic.robots.g1 import constants

    names = list(constants.JOINT_NAMES)
    missing = [j for j in contract.joint_names if j not in names]
    if missing:
        raise ContactMimicError(f"joint '{missing[0]}' of the policy is not a G1 joint; the "
                                "DDS controller drives the G1 29-DoF")
    idx = [names.index(j) for j in contract.joint_names]
    model = mujoco.MjModel.from_xml_path(str(constants.MJCF_PATH))
    ranges = []
    for j in contract.joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        lo, hi = (float(v) for v in model.jnt_range[jid])
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * JOINT_LIMIT_FACTOR
        ranges.append((mid - half, mid + half))
    return SafetyCfg(joint_pos_limits=np.array(ranges),
                     effort=np.array(constants.EFFORT)[idx],
                     damping_kd=np.array(constants.KD)[idx], **phases)
