"""Whole-body inverse kinematics over time: keypoint trajectories -> G1 configurations.

One differential-IK problem per frame, solved with mink (tasks and limits on C MuJoCo) and
the dense QP solver DAQP: keypoint position (and optional orientation) tasks, a posture
regulariser, smoothness toward the previous frame's solution, joint limits, collision
avoidance against obstacle geoms, a floor limit and foot planting. ``docs/retarget.md``
describes the formulation; ``qpos_to_clip`` turns the result into a clip (format v1).

The pieces live in small modules: ``ik_config`` (KeypointTrack, RetargetCfg, RetargetResult,
defaults), ``ik_terms`` (FramePoint, PositionTask, ObstacleLimit, FloorLimit), ``ik_scene``
(scene and geom queries), ``ik_setup`` (the robot's geoms and obstacles, posture costs,
start pose) and ``ik_solver`` (the per-frame QP); their public names are re-exported
here, so ``from contactmimic.retarget.ik import X`` keeps working.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip, default_metadata
from contactmimic.motion.fk import (
    body_poses,
    clip_from_poses,
    joint_qpos_adr,
)
from contactmimic.motion.torch_fk import RobotFK
from contactmimic.retarget.ik_config import (
    DEFAULT_FEET,
    DEFAULT_KEYPOINT_FRAMES,
    DEFAULT_POSITION_COSTS,
    ROOT_KEYPOINT,
    FrameRef,
    KeypointTrack,
    RetargetCfg,
    RetargetResult,
)
from contactmimic.retarget.ik_scene import _as_model, collision_geoms, object_geom_ids
from contactmimic.retarget.ik_solver import _Problem
from contactmimic.retarget.ik_terms import FloorLimit, FramePoint, ObstacleLimit, PositionTask
from contactmimic.robots.g1 import constants as g1

__all__ = [
    "DEFAULT_FEET",
    "DEFAULT_KEYPOINT_FRAMES",
    "DEFAULT_POSITION_COSTS",
    "FloorLimit",
    "FramePoint",
    "FrameRef",
    "KeypointTrack",
    "ObstacleLimit",
    "PositionTask",
    "RetargetCfg",
    "RetargetResult",
    "collision_geoms",
    "keypoints_from_qpos",
    "object_geom_ids",
    "qpos_to_clip",
    "retarget",
]


def retarget(
    track: KeypointTrack,
    scene_spec_or_model: mujoco.MjModel | mujoco.MjSpec | Any,
    cfg: RetargetCfg | None = None,
    obstacle_geoms: Sequence[int | str] = (),
    *,
    objects: Sequence[Any] = (),
    object_poses: Mapping[str, np.ndarray] | None = None,
    init_qpos: np.ndarray | None = None,
    plant: np.ndarray | None = None,
) -> RetargetResult:
    """Solve the G1 configuration of every frame of ``track``.

    Args:
        track: keypoint trajectories (names looked up in ``cfg.keypoint_frames``).
        scene_spec_or_model: the G1 plus obstacles, as an MjModel, MjSpec or SceneCfg.
        cfg: costs and limits (defaults: ``RetargetCfg()``).
        obstacle_geoms: geom names or ids the robot's collision geoms must stay clear of.
        objects: objects (names or ObjectCfg) whose geoms ``f"{name}/..."`` are obstacles.
        object_poses: body name -> (T, 7) pos + wxyz per frame, for mocap or free object
            bodies that move during the clip (all object DoFs are frozen inside a frame).
        init_qpos: (nq,) start configuration; default the standing pose at the frame-0
            pelvis keypoint.
        plant: (T, nfeet) bool, overrides the automatic foot-contact detection.
    """
    problem = _Problem(
        track,
        _as_model(scene_spec_or_model),
        cfg or RetargetCfg(),
        obstacle_geoms,
        objects,
        object_poses,
        init_qpos,
        plant,
    )
    return problem.solve()


def keypoints_from_qpos(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    fps: float,
    names: Sequence[str] | None = None,
    orientations: Sequence[str] = (ROOT_KEYPOINT, "torso"),
    keypoint_frames: Mapping[str, FrameRef] | None = None,
) -> KeypointTrack:
    """Keypoints of robot configurations (T, nq) by forward kinematics: e.g. to re-retarget
    a solved motion around inflated geometry, or to test the solver on reachable targets."""
    frames = dict(keypoint_frames or DEFAULT_KEYPOINT_FRAMES)
    names = tuple(names) if names is not None else tuple(frames)
    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    points = []
    for n in names:
        if n not in frames:
            raise ContactMimicError(f"keypoint {n!r} has no robot frame in keypoint_frames")
        points.append(FramePoint(model, frames[n]))
    data = mujoco.MjData(model)
    pos = np.zeros((qpos.shape[0], len(names), 3))
    ori = {n: np.zeros((qpos.shape[0], 4)) for n in orientations if n in names}
    for t in range(qpos.shape[0]):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        for k, (n, fp) in enumerate(zip(names, points, strict=True)):
            pos[t, k] = fp.point(data)
            if n in ori:
                mujoco.mju_mat2Quat(ori[n][t], fp.xmat(data).ravel())
    return KeypointTrack(fps=fps, names=names, positions=pos, orientations=ori)


def qpos_to_clip(
    mjm: mujoco.MjModel,
    qpos: np.ndarray,
    fps: float,
    metadata: Mapping[str, Any] | None = None,
    *,
    object_name: str = "",
    object_part_names: Sequence[str] = (),
    object_pose: np.ndarray | None = None,
    object_body: str | None = None,
    contact_labels: np.ndarray | None = None,
    contact_body_names: Sequence[str] = g1.CONTACT_BODIES,
    joint_names: Sequence[str] = g1.JOINT_NAMES,
    root_body: str = g1.ROOT_BODY,
) -> MotionClip:
    """A v1 MotionClip from solved configurations (T, nq) of ``mjm`` (robot + objects).

    Body poses are the batched forward kinematics of the robot's bodies (its kinematic tree
    only, depth-first as in robots/g1/g1.xml; ``contactmimic.motion.torch_fk``, equal to C
    MuJoCo's to round-off); velocities are finite differences (``contactmimic.motion.fk``).
    ``object_pose`` (T, 7) is stored as given; with ``object_body`` (a free body of ``mjm``)
    and no ``object_pose`` it is read from FK.
    ``metadata`` overrides ``default_metadata()`` fields."""
    qpos = np.asarray(qpos, dtype=np.float64)
    fk = RobotFK(mjm, root_body)
    ids = fk.body_ids
    body_pos, body_quat = fk.body_poses_from_qpos(qpos)
    if object_pose is None and object_body is not None:
        bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, object_body)
        if bid < 0:
            raise ContactMimicError(f"qpos_to_clip: the model has no body {object_body!r}")
        opos, oquat = body_poses(mjm, qpos, [bid])
        object_pose = np.concatenate((opos[:, 0], oquat[:, 0]), axis=-1)
    jp = qpos[:, joint_qpos_adr(mjm, joint_names)]
    root_index = int(np.flatnonzero(ids == mjm.body(root_body).id)[0])
    return clip_from_poses(
        fps,
        joint_names,
        jp,
        [mjm.body(int(i)).name for i in ids],
        body_pos,
        body_quat,
        root_index=root_index,
        contact_body_names=tuple(contact_body_names),
        contact_labels=None if contact_labels is None else np.asarray(contact_labels, np.uint8),
        object_name=object_name,
        object_part_names=tuple(object_part_names),
        object_pose=None if object_pose is None else np.asarray(object_pose, np.float32),
        metadata=default_metadata(**dict(metadata or {})),
    )
