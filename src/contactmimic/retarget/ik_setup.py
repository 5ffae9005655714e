"""What the per-frame QP of the whole-body IK (``ik_solver._Problem``) is built from: the
robot's root, joints and collision geoms with the obstacles they avoid, the pressed-pair
twins, the posture costs and the start pose.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mink
import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.motion.fk import joint_qpos_adr, robot_body_ids
from contactmimic.retarget.ik_config import ROOT_KEYPOINT, KeypointTrack, RetargetCfg
from contactmimic.retarget.ik_scene import _geom_ids, collision_geoms, object_geom_ids
from contactmimic.robots.g1 import constants as g1


@dataclass(frozen=True)
class RobotGeometry:
    """The robot in the model: its free root joint, joint qpos addresses, the DoFs of other
    bodies (frozen), its collision geoms and the obstacle geoms they avoid."""

    root_joint: int
    joint_qpos_adr: np.ndarray
    frozen_dofs: list[int]
    geoms: list[int]
    obstacles: list[int]


def robot_geometry(model: mujoco.MjModel, cfg: RetargetCfg, obstacle_geoms: Sequence[int | str],
                   objects: Sequence[Any]) -> RobotGeometry:
    """The robot under ``cfg.root_body`` (which needs a free joint) and its obstacles: the
    geoms named, and the objects' (never the robot's own, nor the pressed twins)."""
    robot_bodies = robot_body_ids(model, cfg.root_body)
    root_jnt = model.body_jntadr[model.body(cfg.root_body).id]
    if root_jnt < 0 or model.jnt_type[root_jnt] != mujoco.mjtJoint.mjJNT_FREE:
        raise ContactMimicError(f"robot root body {cfg.root_body!r} has no free joint")
    jadr = joint_qpos_adr(model, cfg.joint_names)
    robot_set = set(int(b) for b in robot_bodies)
    frozen = [d for d in range(model.nv) if int(model.dof_bodyid[d]) not in robot_set]
    robot_geoms = collision_geoms(model, robot_bodies.tolist())
    obstacles = _geom_ids(model, obstacle_geoms)
    for obj in objects:
        obstacles += object_geom_ids(model, obj)
    obstacles = sorted(g for g in set(obstacles) - set(robot_geoms)
                       if not (model.geom(g).name or "").endswith(PRESSED_SUFFIX))
    return RobotGeometry(root_joint=root_jnt, joint_qpos_adr=jadr, frozen_dofs=frozen,
                         geoms=robot_geoms, obstacles=obstacles)


def initial_qpos(
    model: mujoco.MjModel,
    track: KeypointTrack,
    cfg: RetargetCfg,
    root_qadr: int,
    jadr: np.ndarray,
) -> np.ndarray:
    """The G1 default standing pose, moved onto the frame-0 root keypoint and heading."""
    q = model.qpos0.copy()
    q[jadr] = np.array(g1.DEFAULT_JOINT_POS if cfg.joint_names == g1.JOINT_NAMES else 0.0)
    root = np.array([0.0, 0.0, g1.DEFAULT_ROOT_HEIGHT])
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    names = track.names

    def kp(name: str) -> np.ndarray | None:
        if name in names and track.weight(0, names.index(name)) > 0:
            return track.positions[0, names.index(name)]
        return None

    pelvis = kp(ROOT_KEYPOINT)
    left_hip, right_hip = kp("left_hip"), kp("right_hip")
    if pelvis is not None:
        root = pelvis.copy()
    if ROOT_KEYPOINT in track.orientations:
        heading = mink.SO3(np.asarray(track.orientations[ROOT_KEYPOINT][0], dtype=np.float64))
        quat = mink.SO3.from_z_radians(heading.compute_yaw_radians()).wxyz
    elif left_hip is not None and right_hip is not None:
        left = left_hip - right_hip  # the robot's +y axis
        quat = mink.SO3.from_z_radians(np.arctan2(left[1], left[0]) - np.pi / 2).wxyz
    q[root_qadr : root_qadr + 3] = root
    q[root_qadr + 3 : root_qadr + 7] = quat
    return q


PRESSED_SUFFIX = "/pressed"
"""An obstacle geom ``X`` may have a twin ``X/pressed``: the same primitive shrunk by the
press depth (``objects/mjcf.py::pressed_twin_editor``), used only as an obstacle."""


def pressed_pairs(model: mujoco.MjModel, pairs: list[tuple[int, int]],
                   cfg: RetargetCfg) -> list[tuple[int, int]]:
    """``pairs`` with each pressed (robot geom, obstacle geom) pair aimed at the obstacle's
    shrunk twin instead, so the robot geom keeps ``collision_min_distance`` from the twin
    and rests the press depth closer to the real surface (every distance stays positive:
    the witness normals of penetrating geoms are unreliable)."""
    if not cfg.pressed_pairs:
        return pairs
    twin: dict[tuple[int, int], int] = {}
    for robot_names, prefix in cfg.pressed_pairs:
        robot = [int(model.geom(n).id) for n in robot_names]
        found = False
        for g in range(model.ngeom):
            name = model.geom(g).name or ""
            if name.startswith(prefix) and not name.endswith(PRESSED_SUFFIX):
                t = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name + PRESSED_SUFFIX)
                if t < 0:
                    raise ContactMimicError(
                        f"RetargetCfg.pressed_pairs: geom {name} has no twin "
                        f"{name}{PRESSED_SUFFIX}; compile the scene with pressed_twin_editor")
                twin.update({(a, g): int(t) for a in robot})
                found = True
        if not found:
            raise ContactMimicError(f"RetargetCfg.pressed_pairs: no geom is named {prefix}*")
    return [(a, twin.get((a, b), b)) for a, b in pairs]


def posture_costs(model: mujoco.MjModel, cfg: RetargetCfg) -> np.ndarray:
    """(nv,) posture cost per DoF: ``posture_cost``, ``joint_posture_costs`` where named."""
    cost = np.full(model.nv, float(cfg.posture_cost))
    for name, value in cfg.joint_posture_costs.items():
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ContactMimicError(
                f"RetargetCfg.joint_posture_costs names joint '{name}', which the model lacks")
        cost[model.jnt_dofadr[jid]] = float(value)
    return cost
