"""Authored motions: keyframed whole-body sketches relative to objects -> keypoint tracks.

A motion is a few keyframes. Each keyframe is a *sketch* of the robot (joint angles on
top of the default stance and a root pose) plus optional keypoint *targets* in the world
(e.g. a hand on the whiteboard, the pelvis on the seat). Between keyframes everything is
blended with a minimum-jerk profile. Forward kinematics of the blended sketch gives the
keypoints, the targets replace theirs, and the retargeter (``retarget.ik``) turns the
track into a configuration that respects joint limits, the floor and the object's
geometry (so contacts end where the surface is, not inside it).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mink import SO3

from contactmimic.errors import ContactMimicError
from contactmimic.motion.far_variants import FAR_INFLATIONS_M
from contactmimic.objects.parts import ObjectCfg
from contactmimic.retarget.ik import KeypointTrack, keypoints_from_qpos
from contactmimic.retarget.keypoints import ROOT_KEYPOINT
from contactmimic.robots.g1 import constants as g1

Vec3 = tuple[float, float, float]

TRACK_KEYPOINTS: tuple[str, ...] = (
    ROOT_KEYPOINT, "torso", "head",
    "left_hip", "left_knee", "left_foot", "right_hip", "right_knee", "right_foot",
    "left_shoulder", "left_elbow", "left_hand", "right_shoulder", "right_elbow", "right_hand",
)
"""The keypoints an authored track gives the retargeter (a human mocap marker set)."""


@dataclass(frozen=True)
class Pose:
    """A whole-body sketch. ``joints`` adds to the default stance; keys are full joint
    names, or names without the side ("hip_pitch" sets both legs), with or without the
    ``_joint`` suffix. ``root_height`` None puts the lowest sole point on the floor."""

    joints: Mapping[str, float] = field(default_factory=dict)
    root_xy: tuple[float, float] = (0.0, 0.0)
    root_height: float | None = None
    root_pitch: float = 0.0
    root_yaw: float = 0.0
    absolute: bool = False
    """True: ``joints`` are absolute angles instead of offsets from the default stance."""


@dataclass(frozen=True)
class Keyframe:
    t: float
    pose: Pose
    targets: Mapping[str, Vec3] = field(default_factory=dict)
    """Keypoint -> world position that replaces the sketch's keypoint at this time."""


@dataclass(frozen=True)
class MotionScript:
    """Everything needed to author, label and augment one motion."""

    name: str
    description: str
    keyframes: tuple[Keyframe, ...]
    objects: tuple[ObjectCfg, ...]
    target_object: str
    target_parts: tuple[str, ...]
    target_bodies: tuple[str, ...]
    inflations_m: tuple[float, ...] = FAR_INFLATIONS_M
    """Inflations of the target parts, one far variant each (paper appendix C: 5-10 cm);
    empty: no inflated variant."""
    fps: float = 50.0
    object_heights: tuple[tuple[float, float], ...] = ()
    """(time, height) keyframes of a free target object's origin, min-jerk between them
    (the hands carry it); empty: the object stays where it is placed. Only the target may
    be free; the other objects of ``objects`` stand still."""

    @property
    def duration(self) -> float:
        return self.keyframes[-1].t

    def object(self, name: str | None = None) -> ObjectCfg:
        name = name or self.target_object
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise ContactMimicError(f"motion {self.name}: no object named {name!r}")


def min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def _joint_index(name: str) -> list[int]:
    base = name.removesuffix("_joint")
    names = [j.removesuffix("_joint") for j in g1.JOINT_NAMES]
    if base in names:
        return [names.index(base)]
    sided = [i for i, j in enumerate(names) if j in (f"left_{base}", f"right_{base}")]
    if not sided:
        raise ContactMimicError(f"sketch joint {name!r} is not a G1 joint (robots/g1 JOINT_NAMES)")
    return sided


class SketchModel:
    """The robot-only G1 used to turn sketches into configurations and keypoints."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in g1.JOINT_NAMES])
        self.sole_geoms = [m.geom(f"{s}_foot_collision").id for s in ("left", "right")]

    def joint_vector(self, pose: Pose) -> np.ndarray:
        q = np.zeros(len(g1.JOINT_NAMES)) if pose.absolute else np.array(g1.DEFAULT_JOINT_POS)
        for name, value in pose.joints.items():
            for i in _joint_index(name):
                q[i] = value if pose.absolute else q[i] + value
        return q

    def qpos(self, joints: np.ndarray, root_xy: Sequence[float] | np.ndarray,
             root_height: float | None, root_pitch: float, root_yaw: float) -> np.ndarray:
        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        d.qpos[self.qadr] = joints
        d.qpos[3:7] = (SO3.from_z_radians(root_yaw) @ SO3.from_y_radians(root_pitch)).wxyz
        d.qpos[0:2] = root_xy
        d.qpos[2] = 0.0 if root_height is None else root_height
        if root_height is None:
            mujoco.mj_kinematics(m, d)
            d.qpos[2] = -self._lowest_sole_z()
        return d.qpos.copy()

    def _lowest_sole_z(self) -> float:
        m, d = self.model, self.data
        low = np.inf
        for g in self.sole_geoms:
            half = m.geom_size[g]
            rot = d.geom_xmat[g].reshape(3, 3)
            for sx in (-1, 1):
                for sy in (-1, 1):
                    corner = d.geom_xpos[g] + rot @ (half * np.array([sx, sy, -1.0]))
                    low = min(low, corner[2])
        return float(low)


def blend_keyframes(script: MotionScript, sketch: SketchModel) -> np.ndarray:
    """(T, nq) robot-only configurations of the blended sketch at ``script.fps``."""
    kfs = script.keyframes
    if len(kfs) < 2 or any(b.t <= a.t for a, b in itertools.pairwise(kfs)):
        raise ContactMimicError(f"motion {script.name}: needs >= 2 keyframes with rising times")
    n = round(script.duration * script.fps) + 1
    times = np.arange(n) / script.fps
    joints = np.stack([sketch.joint_vector(k.pose) for k in kfs])
    out = np.zeros((n, sketch.model.nq))
    for i, t in enumerate(times):
        j = min(int(np.searchsorted([k.t for k in kfs], t, side="right")) - 1, len(kfs) - 2)
        a, b = kfs[j], kfs[j + 1]
        s = float(min_jerk(np.array((t - a.t) / (b.t - a.t))))
        pa, pb = a.pose, b.pose

        def lerp(x: object, y: object, s: float = s) -> np.ndarray:
            return (1.0 - s) * np.asarray(x, float) + s * np.asarray(y, float)

        height = None
        if pa.root_height is not None or pb.root_height is not None:
            ha = pa.root_height if pa.root_height is not None else _stand_height(sketch, pa)
            hb = pb.root_height if pb.root_height is not None else _stand_height(sketch, pb)
            height = float(lerp(ha, hb))
        out[i] = sketch.qpos(lerp(joints[j], joints[j + 1]), lerp(pa.root_xy, pb.root_xy),
                             height, float(lerp(pa.root_pitch, pb.root_pitch)),
                             float(lerp(pa.root_yaw, pb.root_yaw)))
    return out


def _stand_height(sketch: SketchModel, pose: Pose) -> float:
    q = sketch.qpos(sketch.joint_vector(pose), pose.root_xy, None, pose.root_pitch,
                    pose.root_yaw)
    return float(q[2])


def script_track(script: MotionScript, sketch: SketchModel | None = None
                 ) -> tuple[KeypointTrack, np.ndarray]:
    """The keypoint track of a motion (sketch keypoints with the targets blended in) and
    the sketch configurations (T, nq) of the robot-only model (an IK warm start)."""
    sketch = sketch or SketchModel()
    qpos = blend_keyframes(script, sketch)
    track = keypoints_from_qpos(sketch.model, qpos, script.fps, names=TRACK_KEYPOINTS)
    positions = track.positions.copy()
    times = np.arange(qpos.shape[0]) / script.fps
    kf_times = np.array([k.t for k in script.keyframes])
    for k, name in enumerate(TRACK_KEYPOINTS):
        # per keyframe: the target if given, else the sketch's own keypoint (offset 0)
        offsets = []
        for kf in script.keyframes:
            idx = round(kf.t * script.fps)
            offsets.append(np.asarray(kf.targets[name]) - positions[idx, k]
                           if name in kf.targets else np.zeros(3))
        if not any(np.any(o) for o in offsets):
            continue
        steps = np.stack(offsets)
        for i, t in enumerate(times):
            j = min(int(np.searchsorted(kf_times, t, side="right")) - 1, len(kf_times) - 2)
            s = float(min_jerk(np.array((t - kf_times[j]) / (kf_times[j + 1] - kf_times[j]))))
            positions[i, k] += (1.0 - s) * steps[j] + s * steps[j + 1]
    return KeypointTrack(fps=script.fps, names=track.names, positions=positions,
                         orientations=track.orientations), qpos
