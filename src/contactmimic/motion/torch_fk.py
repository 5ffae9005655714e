"""Batched forward kinematics of the robot on torch (pytorch-kinematics).

The reference body poses of a clip are the robot's forward kinematics at each frame's root
pose and joint positions. ``RobotFK`` computes them for all frames at once: the kinematic
tree below the root body is a pytorch-kinematics chain (one batched pass over the frames,
float64, on the torch device it is given; the tests run it on the CPU), and the root pose,
MuJoCo's free joint, places it in the world. The chain is built from the compiled
``MjModel`` rather than by pytorch-kinematics' MJCF reader: that reader looks joint types
up by MuJoCo enum, which MuJoCo 4's integer joint types do not match (``KeyError`` on the
G1), and it would include the free joint it cannot represent. Poses match C MuJoCo's
``mj_kinematics`` to float64 round-off (``tests/test_fk.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import pytorch_kinematics as pk
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.motion.fk import joint_qpos_adr, robot_body_ids
from contactmimic.utils.math import quat_mul

_JOINT_TYPES = {int(mujoco.mjtJoint.mjJNT_HINGE): "revolute",
                int(mujoco.mjtJoint.mjJNT_SLIDE): "prismatic"}


def _offset(pos: np.ndarray, quat: np.ndarray) -> pk.Transform3d:
    return pk.Transform3d(pos=torch.as_tensor(pos, dtype=torch.float64),
                          rot=torch.as_tensor(quat, dtype=torch.float64), dtype=torch.float64)


def robot_chain(model: mujoco.MjModel, root_body: str) -> pk.Chain:
    """The kinematic tree below ``root_body`` as a pytorch-kinematics chain whose root frame
    is the root body itself (identity offset: its world pose is the free joint's)."""
    root_id = int(robot_body_ids(model, root_body)[0])

    def children(body: int) -> list[pk.Frame]:
        return [frame_of(c) for c in range(body + 1, model.nbody)
                if model.body_parentid[c] == body]

    def frame_of(body: int) -> pk.Frame:
        name = model.body(body).name
        link = pk.Link(name, offset=_offset(model.body_pos[body], model.body_quat[body]))
        if model.body_jntnum[body] == 0:
            joint = pk.Joint(f"{name}_fixed_joint", dtype=torch.float64)
        elif model.body_jntnum[body] == 1:
            j = int(model.body_jntadr[body])
            kind = _JOINT_TYPES.get(int(model.jnt_type[j]))
            if kind is None or np.any(model.jnt_pos[j] != 0.0):
                raise ContactMimicError(
                    f"joint {model.joint(j).name!r} of body {name!r} is not a hinge or slide "
                    "at the body's origin; batched FK supports only those below the root")
            joint = pk.Joint(model.joint(j).name, joint_type=kind, axis=model.jnt_axis[j],
                             dtype=torch.float64)
        else:
            raise ContactMimicError(f"body {name!r} has {model.body_jntnum[body]} joints; "
                                    "batched FK supports one joint per body below the root")
        frame = pk.Frame(name=name, link=link, joint=joint)
        frame.children = children(body)
        return frame

    # No offset and no joint at the root: the free joint sets its world pose.
    name = model.body(root_id).name
    root = pk.Frame(name=name, link=pk.Link(name),
                    joint=pk.Joint(f"{name}_root", dtype=torch.float64))
    root.children = children(root_id)
    return pk.Chain(root, dtype=torch.float64)


class RobotFK:
    """World poses of the robot's bodies (``robot_body_ids`` order: the root body's tree,
    depth-first) from root poses and joint positions, batched over frames."""

    def __init__(self, model: mujoco.MjModel, root_body: str,
                 device: str | torch.device = "cpu") -> None:
        self.device = torch.device(device)
        self.body_ids = robot_body_ids(model, root_body)
        self.body_names = tuple(model.body(int(b)).name for b in self.body_ids)
        self.chain = robot_chain(model, root_body).to(dtype=torch.float64, device=self.device)
        self.joint_names = tuple(self.chain.get_joint_parameter_names())
        root = int(self.body_ids[0])
        free = [j for j in range(model.njnt) if model.jnt_bodyid[j] == root
                and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if not free:
            raise ContactMimicError(f"root body {root_body!r} has no free joint; batched FK "
                                    "places the robot by its free joint's pose")
        self.root_qpos_adr = int(model.jnt_qposadr[free[0]])
        self.joint_qpos_adr = joint_qpos_adr(model, self.joint_names)
        self._nq = model.nq

    def body_poses(self, root_pos: torch.Tensor, root_quat: torch.Tensor,
                   joint_pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Positions (T, nb, 3) and unit wxyz quaternions (T, nb, 4, w >= 0) of the bodies
        for root positions (T, 3), root quaternions (T, 4, any norm) and joint positions
        (T, nj) in ``joint_names`` order."""
        root_quat = root_quat / root_quat.norm(dim=-1, keepdim=True)
        local = self.chain.forward_kinematics(joint_pos)
        mats = torch.stack([local[name].get_matrix() for name in self.body_names], dim=1)
        local_pos, local_quat = mats[..., :3, 3], pk.matrix_to_quaternion(mats[..., :3, :3])
        root_rot = pk.quaternion_to_matrix(root_quat)  # (T, 3, 3)
        pos = root_pos[:, None] + (root_rot[:, None] @ local_pos[..., None])[..., 0]
        quat = quat_mul(root_quat[:, None], local_quat)
        quat = quat / quat.norm(dim=-1, keepdim=True)
        return pos, quat * torch.where(quat[..., :1] < 0.0, -1.0, 1.0)

    def body_poses_from_qpos(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``body_poses`` of configurations (T, nq) of the model: float64 numpy arrays, the
        same layout as ``motion.fk.body_poses`` of ``body_ids``."""
        q = np.asarray(qpos, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != self._nq:
            raise ContactMimicError(f"qpos has shape {q.shape}, expected (T, nq={self._nq})")
        a = self.root_qpos_adr
        t = torch.as_tensor(q, device=self.device)
        pos, quat = self.body_poses(t[:, a:a + 3], t[:, a + 3:a + 7],
                                    t[:, self.joint_qpos_adr])
        return pos.cpu().numpy(), quat.cpu().numpy()


def joint_order(names: Sequence[str], wanted: Sequence[str]) -> list[int]:
    """Indices that take columns ordered as ``names`` to the order of ``wanted``."""
    missing = [n for n in wanted if n not in names]
    if missing:
        raise ContactMimicError(f"the clip has no joints {missing}; use a clip of this robot")
    return [list(names).index(n) for n in wanted]
