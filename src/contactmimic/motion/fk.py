"""Forward kinematics and finite-difference velocities for building motion clips (numpy).

Shared by the authored clip (``tools/make_stand_squat_clip.py``) and the retargeting
pipeline (``contactmimic.retarget.ik.qpos_to_clip``) so that every clip computes body poses
and velocities the same way (``docs/data.md``: central differences inside the clip,
one-sided at the ends; angular velocity from ``q[t+1] * conj(q[t-1])`` in the world frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip
from contactmimic.utils.math import quat_mul


def finite_diff(x: np.ndarray, dt: float) -> np.ndarray:
    """Central differences along axis 0, one-sided at the ends."""
    return np.gradient(x, dt, axis=0)


def angular_velocity(q: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity from wxyz quaternions (T, ..., 4), central differences."""
    q = q.astype(np.float64)
    nxt = np.concatenate((q[1:], q[-1:]))
    prv = np.concatenate((q[:1], q[:-1]))
    span = np.full(q.shape[0], 2.0 * dt)
    span[0] = span[-1] = dt
    conj = prv * np.array([1.0, -1.0, -1.0, -1.0])
    dq = quat_mul(torch.from_numpy(nxt), torch.from_numpy(conj)).numpy()  # prv -> nxt, world
    dq *= np.where(dq[..., :1] < 0.0, -1.0, 1.0)
    vec = dq[..., 1:]
    norm = np.linalg.norm(vec, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(norm, dq[..., :1])
    axis = np.divide(vec, norm, out=np.zeros_like(vec), where=norm > 1e-12)
    return axis * angle / span.reshape(-1, *([1] * (q.ndim - 1)))


def robot_body_ids(model: mujoco.MjModel, root_body: str) -> np.ndarray:
    """Ids of the bodies in the kinematic tree of ``root_body`` (itself included), in model
    (depth-first) order. Objects added to the scene next to the robot are not included."""
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root_body)
    if bid < 0:
        raise ContactMimicError(
            f"the model has no body {root_body!r}; pass the robot's root body name "
            "(its RobotCfg.root_body)"
        )
    root = model.body_rootid[bid]
    ids = [b for b in range(1, model.nbody) if model.body_rootid[b] == root]
    return np.array(ids, dtype=np.int64)


def joint_qpos_adr(model: mujoco.MjModel, joint_names: Sequence[str]) -> np.ndarray:
    """qpos addresses of 1-DoF joints, in the given order."""
    adr = []
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ContactMimicError(
                f"the model has no joint {name!r}; use a model of the robot whose joint "
                "names the clip lists (robots/g1 JOINT_NAMES for the G1)"
            )
        adr.append(model.jnt_qposadr[jid])
    return np.array(adr, dtype=np.int64)


def body_poses(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    body_ids: Sequence[int] | np.ndarray,
    data: mujoco.MjData | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, nb, 3) and unit wxyz quaternions (T, nb, 4) of ``body_ids`` for
    each configuration in ``qpos`` (T, nq), by C MuJoCo ``mj_kinematics`` (float64).

    Mocap bodies keep the pose held in ``data`` (a fresh MjData: the model's defaults)."""
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ContactMimicError(f"qpos has shape {qpos.shape}, expected (T, nq={model.nq})")
    d = mujoco.MjData(model) if data is None else data
    ids = np.asarray(body_ids, dtype=np.int64)
    pos = np.zeros((qpos.shape[0], len(ids), 3))
    quat = np.zeros((qpos.shape[0], len(ids), 4))
    for t in range(qpos.shape[0]):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, d)
        pos[t] = d.xpos[ids]
        quat[t] = d.xquat[ids]
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    return pos, quat


def clip_from_poses(
    fps: float,
    joint_names: Sequence[str],
    joint_pos: np.ndarray,
    body_names: Sequence[str],
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    root_index: int = 0,
    **fields: Any,  # Any: the clip's fields
) -> MotionClip:
    """A MotionClip from joint angles (T, nj) and body poses (T, nb, 3|4); velocities are
    finite differences at ``1 / fps``, the root is ``body_names[root_index]``. Other
    MotionClip fields (metadata, object and contact fields) pass through ``fields``."""
    dt = 1.0 / fps
    body_lin_vel = finite_diff(body_pos, dt)
    body_ang_vel = angular_velocity(body_quat, dt)
    root = root_index
    return MotionClip(
        fps=fps,
        joint_names=tuple(joint_names),
        joint_pos=joint_pos.astype(np.float32),
        joint_vel=finite_diff(joint_pos, dt).astype(np.float32),
        root_pos=body_pos[:, root].astype(np.float32),
        root_quat=body_quat[:, root].astype(np.float32),
        root_lin_vel=body_lin_vel[:, root].astype(np.float32),
        root_ang_vel=body_ang_vel[:, root].astype(np.float32),
        body_names=tuple(body_names),
        body_pos_w=body_pos.astype(np.float32),
        body_quat_w=body_quat.astype(np.float32),
        body_lin_vel_w=body_lin_vel.astype(np.float32),
        body_ang_vel_w=body_ang_vel.astype(np.float32),
        **fields,
    )


def clip_frame_qpos(model: mujoco.MjModel, clip: MotionClip, t: int,
                    qpos: np.ndarray) -> np.ndarray:
    """Write frame ``t`` of a clip's robot (root pose, joints) into ``qpos`` of ``model``
    (other DoFs, e.g. an object's, are left as they are); returns ``qpos``."""
    qpos[:3] = clip.root_pos[t]
    qpos[3:7] = clip.root_quat[t]
    qpos[joint_qpos_adr(model, clip.joint_names)] = clip.joint_pos[t]
    return qpos
