"""HUMOTO import: read a HUMOTO sequence (``.glb``) into human keypoints and object tracks.

HUMOTO ships one binary glTF 2.0 file per sequence: a Mixamo-rig skeleton
(``mixamorig:Hips`` ... ``mixamorig:RightToeBase``) animated at 30 fps and the interacted
objects as animated mesh nodes. This module needs pygltflib (the file), numpy and trimesh
(the object meshes):

* :func:`read_glb` reads the file with pygltflib and decodes its accessors (nodes, the node
  hierarchy, skins, animations, meshes) into a :class:`Gltf`;
* :func:`sample_animation` evaluates every node's animated TRS at a fixed rate and composes
  the hierarchy into global (T, 4, 4) transforms;
* :func:`mixamo_keypoints` maps Mixamo joints to the retargeter's keypoint names and converts
  them to the robot's world frame; :func:`object_tracks` and :func:`object_mesh` do the same
  for the objects;
* :func:`resample_linear` / :func:`resample_poses` change the frame rate (30 -> 50 fps);
* :func:`load_part_map` / :func:`part_faces` split an object mesh into semantic parts.

Frames and units (``docs/humoto.md`` derives them): glTF is Y-up, right-handed, and a
character faces +Z, so its left is +X. The robot world is Z-up with the G1 facing +X and its
left +Y. ``YUP_TO_ZUP`` is the proper rotation (det +1) that takes glTF +Z (forward) to +X,
glTF +X (left) to +Y and glTF +Y (up) to +Z::

    (x, y, z)_zup = s * (z, x, y)_gltf      with s = 0.01 for centimetres (HUMOTO)

Rotations transform as ``R_zup = A @ R_gltf @ A.T``. Every error about the input file is a
one-line :class:`~contactmimic.errors.ClipFormatError` that names the file and the fix.

The pieces live in small modules, whose public names are all re-exported here:
``retarget.gltf`` (reading, on pygltflib), ``gltf_types`` (the parsed file), ``gltf_math``
(transforms, quaternions, ``YUP_TO_ZUP``), ``gltf_anim`` (sampling, resampling) and
``humoto_objects`` (object tracks, meshes, part maps); this module keeps the Mixamo keypoints.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from contactmimic.errors import ClipFormatError
from contactmimic.retarget.gltf import read_glb
from contactmimic.retarget.gltf_anim import (
    get_animation,
    resample_count,
    resample_linear,
    resample_poses,
    sample_animation,
    sample_local,
    sample_times,
)
from contactmimic.retarget.gltf_math import (
    UNIT_SCALE,
    UNITS,
    YUP_TO_ZUP,
    decompose_matrix,
    matrix_to_quat_wxyz,
    polar_rotation,
    quat_xyzw_to_matrix,
    slerp,
    to_zup_points,
    to_zup_rotations,
    trs_matrix,
)
from contactmimic.retarget.gltf_types import (
    Animation,
    Channel,
    Gltf,
    Mesh,
    Node,
    Primitive,
    Skin,
)
from contactmimic.retarget.humoto_objects import (
    DEFAULT_PART,
    PartSpec,
    load_part_map,
    object_mesh,
    object_nodes,
    object_tracks,
    part_faces,
    poses_from_globals,
)
from contactmimic.retarget.keypoints import ROOT_KEYPOINT

if TYPE_CHECKING:
    from contactmimic.retarget.ik_config import KeypointTrack

__all__ = [
    "DEFAULT_PART",
    "G1_LEG_LENGTH_M",
    "HUMAN_LEG_RANGE_M",
    "KEYPOINT_JOINTS",
    "OPTIONAL_KEYPOINTS",
    "UNITS",
    "UNIT_SCALE",
    "YUP_TO_ZUP",
    "Animation",
    "Channel",
    "Gltf",
    "HumanKeypoints",
    "Mesh",
    "Node",
    "PartSpec",
    "Primitive",
    "Skin",
    "canonical_joint_name",
    "decompose_matrix",
    "detect_unit",
    "find_joints",
    "get_animation",
    "leg_length",
    "load_part_map",
    "matrix_to_quat_wxyz",
    "mixamo_keypoints",
    "object_mesh",
    "object_nodes",
    "object_tracks",
    "part_faces",
    "polar_rotation",
    "poses_from_globals",
    "quat_xyzw_to_matrix",
    "read_glb",
    "resample_count",
    "resample_linear",
    "resample_poses",
    "sample_animation",
    "sample_local",
    "sample_times",
    "scale_about",
    "slerp",
    "to_zup_points",
    "to_zup_rotations",
    "trs_matrix",
]


# ---------------------------------------------------------------------------------------------
# Keypoint map: the ONE place that names the keypoints and their Mixamo joints.
# Each keypoint lists Mixamo joint names (namespace prefix stripped) in order of preference.
# ---------------------------------------------------------------------------------------------
KEYPOINT_JOINTS: dict[str, tuple[str, ...]] = {
    ROOT_KEYPOINT: ("Hips",),
    "torso": ("Spine2", "Spine1", "Spine"),
    "head": ("Head", "Neck"),
    "left_hip": ("LeftUpLeg",),
    "left_knee": ("LeftLeg",),
    "left_ankle": ("LeftFoot",),
    "left_toe": ("LeftToeBase",),
    "left_shoulder": ("LeftArm",),
    "left_elbow": ("LeftForeArm",),
    "left_wrist": ("LeftHand",),
    "right_hip": ("RightUpLeg",),
    "right_knee": ("RightLeg",),
    "right_ankle": ("RightFoot",),
    "right_toe": ("RightToeBase",),
    "right_shoulder": ("RightArm",),
    "right_elbow": ("RightForeArm",),
    "right_wrist": ("RightHand",),
}
OPTIONAL_KEYPOINTS: tuple[str, ...] = ("left_toe", "right_toe")  # dropped when absent
# G1 leg: hip_roll_link -> knee_link -> ankle_pitch_link origins in robots/g1/g1.xml (m),
# the counterpart of Mixamo UpLeg -> Leg -> Foot.
G1_LEG_LENGTH_M: float = 0.606
HUMAN_LEG_RANGE_M: tuple[float, float] = (0.3, 1.5)  # plausibility check after conversion

_PREFIX = re.compile(r"^mixamorig\d*_", re.IGNORECASE)


# ---------------------------------------------------------------------------------------------
# Human keypoints
# ---------------------------------------------------------------------------------------------
def canonical_joint_name(name: str) -> str:
    """Strip a Mixamo namespace: ``mixamorig:Hips``, ``mixamorig1:Hips``, ``Armature|mixamorig:
    Hips``, ``mixamorig_Hips`` -> ``Hips`` (a ``#<index>`` duplicate suffix is dropped too)."""
    base = name.split("#", 1)[0]
    base = re.split(r"[:|]", base)[-1]
    return _PREFIX.sub("", base)


@dataclass
class HumanKeypoints:
    """Keypoint track in the robot world frame (Z-up, metres); fields mirror ``KeypointTrack``.

    ``joints`` names the source node of each keypoint; ``scale`` and ``scale_centre`` are the
    uniform scaling applied (``scale_to_robot``), so objects can be scaled the same way.
    """

    fps: float
    names: tuple[str, ...]
    positions: np.ndarray  # (T, K, 3) float64
    joints: tuple[str, ...] = ()
    unit: str = "cm"
    scale: float = 1.0
    scale_centre: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def index(self, name: str) -> int:
        return self.names.index(name)

    def leg_length(self) -> float:
        return leg_length(self.names, self.positions)

    def resampled(self, fps_out: float) -> HumanKeypoints:
        return HumanKeypoints(
            fps_out,
            self.names,
            resample_linear(self.positions, self.fps, fps_out),
            self.joints,
            self.unit,
            self.scale,
            self.scale_centre.copy(),
        )

    def to_track(
        self,
        names: Sequence[str] | None = None,
        frames: int | None = None,
        orientations: Mapping[str, np.ndarray] | None = None,
        weights: np.ndarray | None = None,
    ) -> KeypointTrack:
        """The retargeter's ``KeypointTrack`` (imported lazily from ``retarget.ik``) with the
        keypoints ``names`` (default all) and the first ``frames`` frames (default all), with
        the track's ``orientations`` and ``weights`` (default none)."""
        from contactmimic.retarget.ik import KeypointTrack

        names = self.names if names is None else tuple(names)
        idx = [self.index(n) for n in names]
        pos = self.positions[: frames if frames is not None else len(self.positions), idx]
        return KeypointTrack(fps=self.fps, names=names, positions=pos,
                             orientations=orientations or {}, weights=weights)


def leg_length(names: Sequence[str], positions: np.ndarray) -> float:
    """Median over frames of the mean (hip-knee + knee-ankle) length of both legs."""
    idx = {n: i for i, n in enumerate(names)}
    lengths = []
    for side in ("left", "right"):
        hip, knee, ankle = (positions[:, idx[f"{side}_{j}"]] for j in ("hip", "knee", "ankle"))
        lengths.append(np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1))
    return float(np.median(np.mean(lengths, axis=0)))


def find_joints(names: Sequence[str], where: str = "the file") -> dict[str, str]:
    """Keypoint name -> node name for every keypoint of ``KEYPOINT_JOINTS`` found in ``names``.

    Nodes with a Mixamo namespace win over plain nodes of the same canonical name; two
    candidates that tie raise (the file holds more than one skeleton)."""
    by_joint: dict[str, list[str]] = {}
    for n in names:
        by_joint.setdefault(canonical_joint_name(n).lower(), []).append(n)
    out: dict[str, str] = {}
    for key, joints in KEYPOINT_JOINTS.items():
        for joint in joints:
            cands = by_joint.get(joint.lower(), [])
            if len(cands) > 1:
                rigged = [c for c in cands if c.split("#")[0] != joint]
                cands = rigged if rigged else cands
            if len(cands) > 1:
                raise ClipFormatError(
                    f"{where} has several nodes for Mixamo joint {joint} ({cands}); "
                    "keep one skeleton per sequence"
                )
            if cands:
                out[key] = cands[0]
                break
    missing = [k for k in KEYPOINT_JOINTS if k not in out and k not in OPTIONAL_KEYPOINTS]
    if missing:
        raise ClipFormatError(
            f"{where} lacks the Mixamo joint(s) {[KEYPOINT_JOINTS[k][0] for k in missing]} "
            f"for keypoint(s) {missing}; pass a HUMOTO sequence with a mixamorig skeleton"
        )
    return out


def detect_unit(leg_in_file_units: float) -> str:
    """Guess the length unit from the human leg length in file units."""
    if leg_in_file_units > 300.0:
        return "mm"
    return "cm" if leg_in_file_units > 5.0 else "m"


def mixamo_keypoints(
    source: Gltf | Mapping[str, np.ndarray],
    fps: float | None = None,
    *,
    unit: str = "cm",
    scale_to_robot: float | None = None,
    animation: int | str | None = None,
    check_size: bool = True,
    where: str | None = None,
) -> HumanKeypoints:
    """Mixamo joints -> keypoints (``KEYPOINT_JOINTS``) in the robot world frame.

    ``source`` is a :class:`Gltf` (sampled at ``fps``, default 30) or the dictionary of global
    transforms from :func:`sample_animation` (then ``fps`` is required). ``unit`` is the file's
    length unit (``cm`` for HUMOTO, ``m``, ``mm`` or ``auto`` to guess from the leg length).
    ``scale_to_robot`` is a robot leg length in metres (``G1_LEG_LENGTH_M`` for the G1): all
    positions are scaled uniformly by robot_leg / human_leg about the ground projection of the
    frame-0 pelvis, so the whole motion (strides included) shrinks consistently. ``where``
    names the source in error messages (default: the file name or "the transforms").
    """
    if where is None:
        where = f"file {source.path.name}" if isinstance(source, Gltf) else "the transforms"
    if isinstance(source, Gltf):
        fps = 30.0 if fps is None else fps
        globals_ = sample_animation(source, fps, animation)
    else:
        if fps is None:
            raise ValueError("fps is required when passing sampled global transforms")
        globals_ = dict(source)
    joints = find_joints(list(globals_), where)
    names = tuple(k for k in KEYPOINT_JOINTS if k in joints)
    raw = np.stack([globals_[joints[k]][:, :3, 3] for k in names], axis=1)  # (T, K, 3)
    if unit == "auto":
        unit = detect_unit(leg_length(names, raw))
    positions = to_zup_points(raw, unit)
    human_leg = leg_length(names, positions)
    if check_size and not HUMAN_LEG_RANGE_M[0] <= human_leg <= HUMAN_LEG_RANGE_M[1]:
        guess = detect_unit(leg_length(names, raw))
        raise ClipFormatError(
            f"{where}: the human leg is {human_leg:.3g} m long with unit {unit!r}, outside "
            f"{HUMAN_LEG_RANGE_M} m; the file is probably in {guess}: pass --unit {guess} "
            "(or --unit auto)"
        )
    scale, centre = 1.0, np.zeros(3)
    if scale_to_robot is not None:
        if scale_to_robot <= 0:
            raise ClipFormatError(f"scale_to_robot {scale_to_robot} must be a leg length > 0 m")
        scale = float(scale_to_robot) / human_leg
        centre = positions[0, names.index(ROOT_KEYPOINT)].copy()
        centre[2] = 0.0
        positions = scale_about(positions, scale, centre)
    return HumanKeypoints(
        float(fps), names, positions, tuple(joints[k] for k in names), unit, scale, centre
    )


def scale_about(p: np.ndarray, scale: float, centre: np.ndarray) -> np.ndarray:
    """Uniform scaling of (..., 3) points about ``centre``."""
    return centre + scale * (np.asarray(p, float) - centre)
