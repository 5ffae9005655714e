"""The actor observation of a contract, built in numpy from MuJoCo's C state (``MjData``
after a kinematics pass) and the reference clip, term by term as docs/deploy.md defines
them. No torch, no warp: this is what a robot's controller computes each policy tick."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from contactmimic.deploy.contract import PolicyContract
from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip

GRAVITY_W = np.array([0.0, 0.0, -1.0])


# quaternions (w, x, y, z) ------------------------------------------------------
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], -1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=np.float64) * np.array([1.0, -1.0, -1.0, -1.0])


def yaw_quat(q: np.ndarray) -> np.ndarray:
    """The heading (rotation about world z) part of q."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    half = 0.5 * np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], -1)


def rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q)^T v, broadcast over leading axes."""
    return np.einsum("...ji,...j->...i", quat_to_matrix(q), v)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", quat_to_matrix(q), v)


def first_two_columns(q: np.ndarray) -> np.ndarray:
    """The first two columns of R(q), row by row: (r00, r01, r10, r11, r20, r21)."""
    return quat_to_matrix(q)[..., :, :2].reshape(*np.shape(q)[:-1], 6)


# the robot in MuJoCo's C state ---------------------------------------------------
@dataclass(frozen=True)
class RobotAddresses:
    """Where the contract's joints and bodies live in a MuJoCo model."""

    root_qpos: int
    root_dof: int
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    actuators: np.ndarray
    anchor: int
    keypoints: np.ndarray

    @staticmethod
    def of(model: mujoco.MjModel, c: PolicyContract) -> RobotAddresses:
        def body(name: str) -> int:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if i < 0:
                raise ContactMimicError(f"body '{name}' of the policy is not in the scene")
            return int(i)

        jids = []
        for name in c.joint_names:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                raise ContactMimicError(f"joint '{name}' of the policy is not in the scene")
            jids.append(j)
        acts = []
        for j, name in zip(jids, c.joint_names, strict=True):
            match = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == j]
            if len(match) != 1:
                raise ContactMimicError(f"joint '{name}' needs exactly one actuator in the scene")
            acts.append(match[0])
        root = body(c.root_body)
        rj = int(model.body_jntadr[root])
        if rj < 0 or model.jnt_type[rj] != mujoco.mjtJoint.mjJNT_FREE:
            raise ContactMimicError(f"root body '{c.root_body}' has no free joint in the scene")
        return RobotAddresses(
            root_qpos=int(model.jnt_qposadr[rj]), root_dof=int(model.jnt_dofadr[rj]),
            joint_qpos=np.array([model.jnt_qposadr[j] for j in jids]),
            joint_dof=np.array([model.jnt_dofadr[j] for j in jids]),
            actuators=np.array(acts), anchor=body(c.anchor_body),
            keypoints=np.array([body(b) for b in c.keypoint_bodies]))


@dataclass
class ObservationInputs:
    """Everything one observation is made of, at one policy tick."""

    data: mujoco.MjData
    frame: int
    """Reference frame (0 at the episode start, +1 per policy tick)."""
    last_action: np.ndarray
    contact_command: np.ndarray | None = None
    """(B,) the label vector the policy is conditioned on (contact tasks)."""


class ObservationBuilder:
    """``build(inputs) -> (1, n) float32``: the actor observation of ``contract``."""

    def __init__(self, contract: PolicyContract, model: mujoco.MjModel, clip: MotionClip) -> None:
        self.contract = contract
        self.addr = RobotAddresses.of(model, contract)
        missing = [b for b in (contract.anchor_body, *contract.keypoint_bodies)
                   if b not in clip.body_names]
        if missing:
            raise ContactMimicError(f"body '{missing[0]}' of the policy is not in the clip")
        if list(clip.joint_names) != list(contract.joint_names):
            raise ContactMimicError("the clip's joints differ from the policy's; use the "
                                    "clip the policy was trained on")
        anchor = clip.body_names.index(contract.anchor_body)
        idx = [clip.body_names.index(b) for b in contract.keypoint_bodies]
        self.ref_joint_pos = clip.joint_pos.astype(np.float64)
        self.ref_joint_vel = clip.joint_vel.astype(np.float64)
        self.ref_anchor_pos = clip.body_pos_w[:, anchor].astype(np.float64)
        self.ref_anchor_quat = clip.body_quat_w[:, anchor].astype(np.float64)
        self.ref_body_pos = clip.body_pos_w[:, idx].astype(np.float64)
        self.ref_body_quat = clip.body_quat_w[:, idx].astype(np.float64)
        self.num_frames = clip.num_frames
        self._terms: dict[str, Callable[[ObservationInputs], np.ndarray]] = {
            "reference_joint_command": self._reference_joint_command,
            "reference_anchor_pos_b": lambda i: self._anchor_error(i)[0],
            "reference_anchor_ori_b": lambda i: first_two_columns(self._anchor_error(i)[1]),
            "base_lin_vel_b": self._base_lin_vel_b,
            "base_ang_vel_b": lambda i: self._root_qvel(i)[3:],
            "projected_gravity_b": lambda i: rotate_inverse(self._root_quat(i), GRAVITY_W),
            "joint_pos_rel": lambda i: self.joint_pos(i.data) - contract.default_joint_pos,
            "joint_pos": lambda i: self.joint_pos(i.data),
            "joint_vel": lambda i: i.data.qvel[self.addr.joint_dof],
            "last_action": lambda i: np.asarray(i.last_action, dtype=np.float64),
            "reference_keypoints_b": self._keypoints_b,
            "reference_keypoints_relative_b": self._keypoints_relative_b,
            "contact_command": self._contact_command,
            "reference_anchor_ori_start_b": self._anchor_ori_start_b,
            "reference_keypoints_anchor_b": self._keypoints_anchor_b,
        }
        self._start: tuple[np.ndarray, np.ndarray] | None = None

    def start_episode(self) -> None:
        """Forget the start headings: the next observation is the episode's first (the
        onboard terms take the robot's and the reference's headings from it)."""
        self._start = None

    # robot reads
    def joint_pos(self, data: mujoco.MjData) -> np.ndarray:
        return np.asarray(data.qpos[self.addr.joint_qpos], dtype=np.float64)

    def _root_quat(self, i: ObservationInputs) -> np.ndarray:
        a = self.addr.root_qpos
        return np.asarray(i.data.qpos[a + 3 : a + 7], dtype=np.float64)

    def _root_qvel(self, i: ObservationInputs) -> np.ndarray:
        d = self.addr.root_dof
        return np.asarray(i.data.qvel[d : d + 6], dtype=np.float64)

    def anchor_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        return (np.array(data.xpos[self.addr.anchor], dtype=np.float64),
                np.array(data.xquat[self.addr.anchor], dtype=np.float64))

    # terms
    def _frame(self, i: ObservationInputs) -> int:
        return min(max(i.frame, 0), self.num_frames - 1)

    def _reference_joint_command(self, i: ObservationInputs) -> np.ndarray:
        t = self._frame(i)
        return np.concatenate((self.ref_joint_pos[t], self.ref_joint_vel[t]))

    def _anchor_error(self, i: ObservationInputs) -> tuple[np.ndarray, np.ndarray]:
        """The reference anchor in the robot anchor frame: position and quaternion."""
        t = self._frame(i)
        pos, quat = self.anchor_pose(i.data)
        return (rotate_inverse(quat, self.ref_anchor_pos[t] - pos),
                quat_mul(quat_conj(quat), self.ref_anchor_quat[t]))

    def _base_lin_vel_b(self, i: ObservationInputs) -> np.ndarray:
        return rotate_inverse(self._root_quat(i), self._root_qvel(i)[:3])

    def _keypoints_b(self, i: ObservationInputs) -> np.ndarray:
        pos, quat = self.anchor_pose(i.data)
        return rotate_inverse(quat, self.ref_body_pos[self._frame(i)] - pos).reshape(-1)

    def reference_around_robot(self, data: mujoco.MjData, frame: int
                               ) -> tuple[np.ndarray, np.ndarray]:
        """The reference bodies of ``frame`` re-expressed around the robot as it is: xy of
        the robot anchor, z of the reference anchor, turned by the heading difference."""
        t = min(max(frame, 0), self.num_frames - 1)
        pos, quat = self.anchor_pose(data)
        ref_pos, ref_quat = self.ref_anchor_pos[t], self.ref_anchor_quat[t]
        delta_pos = np.concatenate((pos[:2], ref_pos[2:]))
        delta = yaw_quat(quat_mul(quat, quat_conj(ref_quat)))
        body = delta_pos + rotate(delta, self.ref_body_pos[t] - ref_pos)
        return body, quat_mul(np.broadcast_to(delta, self.ref_body_quat[t].shape),
                              self.ref_body_quat[t])

    def _keypoints_relative_b(self, i: ObservationInputs) -> np.ndarray:
        body, _ = self.reference_around_robot(i.data, i.frame)
        pos, quat = self.anchor_pose(i.data)
        return rotate_inverse(quat, body - pos).reshape(-1)

    def _start_frames(self, i: ObservationInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The robot and reference anchor orientations with their start headings taken off,
        and the reference's start heading (recorded at the episode's first observation)."""
        _, quat = self.anchor_pose(i.data)
        ref = self.ref_anchor_quat[self._frame(i)]
        if self._start is None:
            self._start = (yaw_quat(quat), yaw_quat(ref))
        robot_yaw, ref_yaw = self._start
        return quat_mul(quat_conj(robot_yaw), quat), quat_mul(quat_conj(ref_yaw), ref), ref_yaw

    def _anchor_ori_start_b(self, i: ObservationInputs) -> np.ndarray:
        robot, ref, _ = self._start_frames(i)
        return first_two_columns(quat_mul(quat_conj(robot), ref))

    def _keypoints_anchor_b(self, i: ObservationInputs) -> np.ndarray:
        robot, _, ref_yaw = self._start_frames(i)
        t = self._frame(i)
        rel = rotate_inverse(ref_yaw, self.ref_body_pos[t] - self.ref_anchor_pos[t])
        return rotate_inverse(robot, rel).reshape(-1)

    def _contact_command(self, i: ObservationInputs) -> np.ndarray:
        if i.contact_command is None:
            raise ContactMimicError("the policy observes a contact command; give one")
        return np.asarray(i.contact_command, dtype=np.float64)

    # the whole observation
    def term(self, kind: str, inputs: ObservationInputs) -> np.ndarray:
        return np.asarray(self._terms[kind](inputs), dtype=np.float64).reshape(-1)

    def build(self, inputs: ObservationInputs) -> np.ndarray:
        parts = []
        for t in self.contract.terms:
            v = self.term(t.kind, inputs)
            if v.size != t.width:
                raise ContactMimicError(
                    f"observation term '{t.name}' has {v.size} values here but {t.width} in "
                    "the policy's layout; use the clip and scene the policy was trained on")
            if t.clip is not None:
                v = np.clip(v, t.clip[0], t.clip[1])
            if t.scale is not None:
                v = v * t.scale
            parts.append(v)
        return np.concatenate(parts).astype(np.float32)[None]
