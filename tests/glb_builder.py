"""A tiny glTF 2.0 binary (GLB) writer for tests: nodes, meshes, skins and animations.

Only what the HUMOTO reader tests need; all float data is stored as float32, indices as
uint32. ``GlbBuilder().to_bytes()`` returns a valid GLB (12-byte header, JSON chunk padded
with spaces, BIN chunk padded with zeros).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

_TYPE_BY_WIDTH = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}


class GlbBuilder:
    def __init__(self) -> None:
        self.doc: dict[str, Any] = {
            "asset": {"version": "2.0", "generator": "contactmimic tests"},
            "scene": 0,
            "scenes": [{"nodes": []}],
            "nodes": [],
            "meshes": [],
            "accessors": [],
            "bufferViews": [],
            "buffers": [],
        }
        self.blob = bytearray()

    def accessor(self, data: np.ndarray, component: int = 5126, minmax: bool = False) -> int:
        arr = np.asarray(data)
        width = 1 if arr.ndim == 1 else int(np.prod(arr.shape[1:]))
        dtype = "<f4" if component == 5126 else "<u4"
        raw = np.ascontiguousarray(arr.reshape(len(arr), width).astype(dtype)).tobytes()
        self.blob.extend(b"\x00" * (-len(self.blob) % 4))
        self.doc["bufferViews"].append(
            {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw)}
        )
        self.blob.extend(raw)
        acc: dict[str, Any] = {
            "bufferView": len(self.doc["bufferViews"]) - 1,
            "componentType": component,
            "count": len(arr),
            "type": _TYPE_BY_WIDTH[width],
        }
        if minmax:
            flat = arr.reshape(len(arr), width)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def node(
        self,
        name: str,
        parent: int | None = None,
        translation: Sequence[float] | None = None,
        rotation: Sequence[float] | None = None,
        scale: Sequence[float] | None = None,
        mesh: int | None = None,
        skin: int | None = None,
    ) -> int:
        node: dict[str, Any] = {"name": name}
        for key, value in (("translation", translation), ("rotation", rotation), ("scale", scale)):
            if value is not None:
                node[key] = [float(v) for v in value]
        if mesh is not None:
            node["mesh"] = mesh
        if skin is not None:
            node["skin"] = skin
        self.doc["nodes"].append(node)
        idx = len(self.doc["nodes"]) - 1
        if parent is None:
            self.doc["scenes"][0]["nodes"].append(idx)
        else:
            self.doc["nodes"][parent].setdefault("children", []).append(idx)
        return idx

    def mesh(self, name: str, primitives: Sequence[tuple[np.ndarray, np.ndarray]]) -> int:
        prims = []
        for positions, faces in primitives:
            prims.append(
                {
                    "attributes": {"POSITION": self.accessor(positions, minmax=True)},
                    "indices": self.accessor(np.asarray(faces).reshape(-1), component=5125),
                    "mode": 4,
                }
            )
        self.doc["meshes"].append({"name": name, "primitives": prims})
        return len(self.doc["meshes"]) - 1

    def skin(
        self, joints: Sequence[int], inverse_bind: np.ndarray | None = None, name: str = "Armature"
    ) -> int:
        """``inverse_bind``: (J, 4, 4) row-major matrices (stored column-major, as glTF does)."""
        inv = np.tile(np.eye(4), (len(joints), 1, 1)) if inverse_bind is None else inverse_bind
        self.doc.setdefault("skins", []).append(
            {
                "name": name,
                "joints": list(joints),
                "inverseBindMatrices": self.accessor(inv.transpose(0, 2, 1).reshape(-1, 16)),
            }
        )
        return len(self.doc["skins"]) - 1

    def animation(
        self,
        channels: Sequence[tuple[int, str, np.ndarray, np.ndarray, str]],
        name: str = "Take 001",
    ) -> None:
        """``channels``: (node, path, times (N,), values (N, 3|4), interpolation)."""
        samplers, chans = [], []
        for node, path, times, values, interp in channels:
            samplers.append(
                {
                    "input": self.accessor(np.asarray(times), minmax=True),
                    "output": self.accessor(np.asarray(values)),
                    "interpolation": interp,
                }
            )
            chans.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})
        self.doc.setdefault("animations", []).append(
            {"name": name, "samplers": samplers, "channels": chans}
        )

    def to_bytes(self) -> bytes:
        blob = bytes(self.blob) + b"\x00" * (-len(self.blob) % 4)
        doc = dict(self.doc)
        doc["buffers"] = [{"byteLength": len(blob)}]
        js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
        js += b" " * (-len(js) % 4)
        body = struct.pack("<II", len(js), 0x4E4F534A) + js
        body += struct.pack("<II", len(blob), 0x004E4942) + blob
        return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


# ----------------------------------------------------------------------------- a reach sequence
def _quat_z_xyzw(angle: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])


def _box(half: Sequence[float], centre: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    faces = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    )  # fmt: skip
    return corners * np.asarray(half, float) + np.asarray(centre, float), faces


# Mixamo T-pose (cm, glTF axes: the character faces +Z, its left is +X, Y up).
T_POSE: dict[str, tuple[str | None, tuple[float, float, float]]] = {
    "Hips": (None, (0.0, 95.0, 0.0)),
    "Spine": ("Hips", (0.0, 10.0, 0.0)),
    "Spine1": ("Spine", (0.0, 10.0, 0.0)),
    "Spine2": ("Spine1", (0.0, 10.0, 0.0)),
    "Neck": ("Spine2", (0.0, 15.0, 0.0)),
    "Head": ("Neck", (0.0, 10.0, 0.0)),
}
for _side, _sx in (("Left", 1.0), ("Right", -1.0)):
    for _joint, _parent, (_x, _y, _z) in (
        ("Shoulder", "Spine2", (8.0, 12.0, 0.0)),
        ("Arm", "Shoulder", (10.0, 0.0, 0.0)),
        ("ForeArm", "Arm", (25.0, 0.0, 0.0)),
        ("Hand", "ForeArm", (25.0, 0.0, 0.0)),
        ("UpLeg", "Hips", (9.0, -5.0, 0.0)),
        ("Leg", "UpLeg", (0.0, -42.0, 0.0)),
        ("Foot", "Leg", (0.0, -40.0, 0.0)),
        ("ToeBase", "Foot", (0.0, -8.0, 12.0)),
    ):
        _p = _parent if _parent in ("Spine2", "Hips") else f"{_side}{_parent}"
        T_POSE[f"{_side}{_joint}"] = (_p, (_sx * _x, _y, _z))

REACH_DURATION_S = 1.2
REACH_ANGLE = np.radians(45.0)
"""The right arm turns down by this about the forward axis over the first half, then holds:
the right hand (50 cm from the arm joint) ends 3.4 cm inside the stand's top."""
STAND_AT = (-53.0, 0.0, 0.0)
STAND_TOP = ((12.0, 2.0, 12.0), (0.0, 103.0, 0.0))  # half-sizes, centre: top face at 105 cm
STAND_POST = ((4.0, 50.0, 4.0), (0.0, 50.0, 0.0))  # 0 to 100 cm, 1 cm below the top


def _skinned_t_pose(b: GlbBuilder) -> dict[str, int]:
    """The Mixamo skeleton in its T-pose with a skinned body mesh; returns the joint nodes."""
    ids: dict[str, int] = {}
    for joint, (parent, offset) in T_POSE.items():
        ids[joint] = b.node(
            "mixamorig:" + joint, parent=None if parent is None else ids[parent], translation=offset
        )
    skin = b.skin([ids[j] for j in T_POSE])
    b.node("Body", mesh=b.mesh("BodyMesh", [_box((20.0, 80.0, 10.0), (0, 90, 0))]), skin=skin)
    return ids


CRATE_AT = (50.0, 0.0, 30.0)
CRATE = ((10.0, 10.0, 10.0), (0.0, 10.0, 0.0))  # half-sizes, centre: on the floor


def reach_sequence(with_object: bool = True, object_name: str = "Stand",
                   slide_cm: float = 0.0, crate: bool = False) -> bytes:
    """A human stands and lowers the right hand onto the top of a stand beside it: the stand
    is an animated mesh node with two primitives, the top (primitive 0) and the post
    (primitive 1); its keys are constant (it is fixed) unless ``slide_cm`` slides it along
    glTF z over the sequence; with ``with_object=False`` it is left out. ``crate``: a second,
    static object (a mesh node with no animation, one primitive) on the floor at the
    human's front left, which nothing touches."""
    b = GlbBuilder()
    ids = _skinned_t_pose(b)
    n = 37
    times = np.linspace(0.0, REACH_DURATION_S, n)
    angle = REACH_ANGLE * np.clip(times / (REACH_DURATION_S / 2), 0.0, 1.0)
    channels = [
        (ids["RightArm"], "rotation", times, np.stack([_quat_z_xyzw(a) for a in angle]), "LINEAR"),
        (ids["Hips"], "translation", times[[0, -1]], np.tile(T_POSE["Hips"][1], (2, 1)), "LINEAR"),
    ]
    if with_object:
        stand = b.mesh(f"{object_name}Mesh", [_box(*STAND_TOP), _box(*STAND_POST)])
        node = b.node(object_name, translation=STAND_AT, mesh=stand)
        keys = np.array([STAND_AT, np.add(STAND_AT, (0.0, 0.0, slide_cm))])
        channels.append((node, "translation", times[[0, -1]], keys, "LINEAR"))
    if crate:
        b.node("Crate", translation=CRATE_AT, mesh=b.mesh("CrateMesh", [_box(*CRATE)]))
    b.animation(channels)
    return b.to_bytes()


MIRROR_STAND_X = 53.0
"""The two stands of ``mirrored_reach_sequence`` stand this far (cm) to either side."""


def mirrored_reach_sequence() -> bytes:
    """Mirror-symmetric about the character's sagittal plane: both arms turn down together
    onto two stands at x = +-MIRROR_STAND_X (one object, parts ``top`` = primitives 0-1 and
    ``post`` = 2-3)."""
    b = GlbBuilder()
    ids = _skinned_t_pose(b)
    times = np.linspace(0.0, REACH_DURATION_S, 37)
    angle = REACH_ANGLE * np.clip(times / (REACH_DURATION_S / 2), 0.0, 1.0)
    x = MIRROR_STAND_X
    boxes = [_box((12.0, 2.0, 12.0), (x, 103.0, 0.0)), _box((12.0, 2.0, 12.0), (-x, 103.0, 0.0)),
             _box((4.0, 50.0, 4.0), (x, 50.0, 0.0)), _box((4.0, 50.0, 4.0), (-x, 50.0, 0.0))]
    node = b.node("Stands", translation=(0.0, 0.0, 0.0), mesh=b.mesh("StandsMesh", boxes))
    b.animation([
        (ids["RightArm"], "rotation", times, np.stack([_quat_z_xyzw(a) for a in angle]), "LINEAR"),
        (ids["LeftArm"], "rotation", times, np.stack([_quat_z_xyzw(-a) for a in angle]), "LINEAR"),
        (ids["Hips"], "translation", times[[0, -1]], np.tile(T_POSE["Hips"][1], (2, 1)), "LINEAR"),
        (node, "translation", times[[0, -1]], np.zeros((2, 3)), "LINEAR"),
    ])
    return b.to_bytes()
