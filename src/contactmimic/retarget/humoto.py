"""HUMOTO import: read a HUMOTO sequence (``.glb``) into human keypoints and object tracks.

HUMOTO ships one binary glTF 2.0 file per sequence: a Mixamo-rig skeleton
(``mixamorig:Hips`` ... ``mixamorig:RightToeBase``) animated at 30 fps and the interacted
objects as animated mesh nodes. This module needs only numpy (and trimesh for the object
meshes):

* :func:`read_glb` parses the GLB container, the JSON and the binary buffer (accessors,
  nodes, the node hierarchy, skins, animations, meshes) into a :class:`Gltf`;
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
"""

from __future__ import annotations

import base64
import json
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from contactmimic.errors import ClipFormatError

# ---------------------------------------------------------------------------------------------
# Keypoint map: the ONE place that names the keypoints and their Mixamo joints.
# Each keypoint lists Mixamo joint names (namespace prefix stripped) in order of preference.
# ---------------------------------------------------------------------------------------------
KEYPOINT_JOINTS: dict[str, tuple[str, ...]] = {
    "pelvis": ("Hips",),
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

# glTF (Y-up, +Z forward, +X left) -> robot world (Z-up, +X forward, +Y left); det = +1.
YUP_TO_ZUP: np.ndarray = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
UNIT_SCALE: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNITS: tuple[str, ...] = (*UNIT_SCALE, "auto")
# G1 leg: hip_roll_link -> knee_link -> ankle_pitch_link origins in robots/g1/g1.xml (m),
# the counterpart of Mixamo UpLeg -> Leg -> Foot.
G1_LEG_LENGTH_M: float = 0.606
HUMAN_LEG_RANGE_M: tuple[float, float] = (0.3, 1.5)  # plausibility check after conversion
DEFAULT_PART: str = "surface"

_FIX = "pass a HUMOTO sequence .glb (glTF 2.0 binary)"
_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_COMPONENTS: dict[int, np.dtype] = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
_NORMALIZE: dict[int, float] = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
_TYPES: dict[str, int] = {
    "SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16,
}  # fmt: skip
_PATH_WIDTH: dict[str, int] = {"translation": 3, "rotation": 4, "scale": 3}
_PREFIX = re.compile(r"^mixamorig\d*_", re.IGNORECASE)


# ---------------------------------------------------------------------------------------------
# Parsed file
# ---------------------------------------------------------------------------------------------
@dataclass
class Node:
    """One glTF node; ``rotation`` is a quaternion in glTF order (x, y, z, w)."""

    name: str
    translation: np.ndarray  # (3,)
    rotation: np.ndarray  # (4,) xyzw
    scale: np.ndarray  # (3,)
    matrix: np.ndarray | None  # (4, 4) when the node is given by a matrix
    children: tuple[int, ...]
    mesh: int | None
    skin: int | None

    def local_matrix(self) -> np.ndarray:
        if self.matrix is not None:
            return self.matrix.copy()
        return trs_matrix(self.translation, self.rotation, self.scale)


@dataclass
class Skin:
    name: str
    joints: tuple[int, ...]
    skeleton: int | None
    inverse_bind_matrices: np.ndarray | None  # (J, 4, 4)


@dataclass
class Channel:
    """One animated property of one node: ``values`` (N, 3) or (N, 4 xyzw) at ``times`` (N,)."""

    node: int
    path: str  # translation | rotation | scale
    interpolation: str  # LINEAR | STEP
    times: np.ndarray
    values: np.ndarray


@dataclass
class Animation:
    name: str
    channels: list[Channel]

    @property
    def start(self) -> float:
        return min(float(c.times[0]) for c in self.channels)

    @property
    def end(self) -> float:
        return max(float(c.times[-1]) for c in self.channels)

    def keyframe_fps(self) -> float | None:
        """Median keyframe rate of the channels with more than two keys (None if none)."""
        steps = [np.diff(c.times) for c in self.channels if len(c.times) > 2]
        if not steps:
            return None
        dt = float(np.median(np.concatenate(steps)))
        return 1.0 / dt if dt > 0 else None


@dataclass
class Primitive:
    positions: np.ndarray  # (V, 3) float64, node-local file units
    faces: np.ndarray  # (F, 3) int64 triangles


@dataclass
class Mesh:
    name: str
    primitives: list[Primitive]


@dataclass
class Gltf:
    """A parsed glTF 2.0 file. ``node_names`` are unique keys (duplicates get ``#<index>``)."""

    path: Path
    json: dict[str, Any]
    nodes: list[Node]
    parents: np.ndarray  # (num_nodes,) int, -1 for roots
    node_names: tuple[str, ...]
    skins: list[Skin]
    animations: list[Animation]
    meshes: list[Mesh]
    buffers: list[bytes] = field(repr=False, default_factory=list)

    def node_index(self, node: int | str) -> int:
        if isinstance(node, (int, np.integer)):
            if not 0 <= int(node) < len(self.nodes):
                raise ClipFormatError(
                    f"file {self.path.name}: no node {int(node)} (it has {len(self.nodes)})"
                )
            return int(node)
        if node in self.node_names:
            return self.node_names.index(node)
        raise ClipFormatError(
            f"file {self.path.name} has no node named {node!r}; nodes with meshes: "
            f"{[self.node_names[i] for i, n in enumerate(self.nodes) if n.mesh is not None]}"
        )

    def joint_nodes(self) -> set[int]:
        return {j for s in self.skins for j in s.joints}

    def rest_globals(self) -> np.ndarray:
        """Global (num_nodes, 4, 4) transforms of the unanimated (rest) scene."""
        local = np.zeros((len(self.nodes), 1, 4, 4))
        for i, n in enumerate(self.nodes):
            local[i, 0] = n.local_matrix()
        return _compose(self, local)[:, 0]


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------
def read_glb(path: str | Path) -> Gltf:
    """Parse a binary glTF 2.0 (``.glb``) file; a ``.gltf`` JSON file is accepted as well."""
    path = Path(path)
    name = path.name
    if not path.is_file():
        raise ClipFormatError(f"file {path} does not exist; {_FIX}")
    data = path.read_bytes()
    if path.suffix.lower() == ".gltf":
        return _parse(path, _json(data, name), None)
    if len(data) < 12:
        raise ClipFormatError(
            f"file {name} is not a GLB ({len(data)} bytes, shorter than the 12-byte header); {_FIX}"
        )
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != _GLB_MAGIC:
        raise ClipFormatError(f"file {name} is not a GLB (bad magic {magic!r}); {_FIX}")
    if version != 2:
        raise ClipFormatError(
            f"file {name} is GLB version {version}, only version 2 (glTF 2.0) is read; "
            "re-export it as glTF 2.0 binary"
        )
    if length > len(data):
        raise ClipFormatError(
            f"file {name} is truncated: the GLB header declares {length} bytes but the file has "
            f"{len(data)}; copy or export the sequence again"
        )
    offset, chunks = 12, []
    while offset < length:
        if offset + 8 > length:
            raise ClipFormatError(
                f"file {name} is truncated inside a chunk header at byte {offset}; "
                "copy or export the sequence again"
            )
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        start, stop = offset + 8, offset + 8 + chunk_len
        if stop > length:
            raise ClipFormatError(
                f"file {name} is truncated: chunk {len(chunks)} needs bytes {start}..{stop} of "
                f"{length}; copy or export the sequence again"
            )
        chunks.append((chunk_type, data[start:stop]))
        offset = stop + (-stop % 4)  # chunks are 4-byte aligned
    if not chunks or chunks[0][0] != _CHUNK_JSON:
        raise ClipFormatError(f"file {name} is not a valid GLB (first chunk is not JSON); {_FIX}")
    bin_chunk = next((c for t, c in chunks[1:] if t == _CHUNK_BIN), None)
    return _parse(path, _json(chunks[0][1], name), bin_chunk)


def _json(raw: bytes, name: str) -> dict[str, Any]:
    try:
        doc = json.loads(raw.decode("utf-8").rstrip("\x00 "))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ClipFormatError(
            f"file {name}: its glTF JSON is not valid ({str(exc).splitlines()[0]}); {_FIX}"
        ) from exc
    if not isinstance(doc, dict):
        raise ClipFormatError(f"file {name}: its glTF JSON is not an object; {_FIX}")
    version = str(doc.get("asset", {}).get("version", ""))
    if not version.startswith("2"):
        raise ClipFormatError(
            f"file {name}: glTF asset version {version or 'missing'!r} is not 2.x; {_FIX}"
        )
    return doc


class _Reader:
    """Accessor decoding with bounds checks against the file's buffers."""

    def __init__(self, path: Path, doc: dict[str, Any], bin_chunk: bytes | None) -> None:
        self.name, self.doc = path.name, doc
        self.buffers: list[bytes] = []
        for i, buf in enumerate(doc.get("buffers", [])):
            uri = buf.get("uri")
            if uri is None:
                if i != 0 or bin_chunk is None:
                    raise self.fail(f"buffer {i} has no uri and there is no GLB BIN chunk")
                blob = bin_chunk
            elif uri.startswith("data:"):
                blob = base64.b64decode(uri.split(",", 1)[1])
            else:
                ext = path.parent / uri
                if not ext.is_file():
                    raise self.fail(f"buffer {i} refers to {uri!r}, which is not next to the file")
                blob = ext.read_bytes()
            need = int(buf.get("byteLength", len(blob)))
            if need > len(blob):
                raise self.fail(f"buffer {i} declares {need} bytes but has {len(blob)} (truncated)")
            self.buffers.append(blob)

    def fail(self, problem: str) -> ClipFormatError:
        return ClipFormatError(f"file {self.name}: {problem}; copy or export the sequence again")

    def item(self, key: str, index: Any) -> dict[str, Any]:
        items = self.doc.get(key, [])
        if not isinstance(index, int) or not 0 <= index < len(items):
            raise self.fail(f"{key} index {index!r} is out of range (the file has {len(items)})")
        return items[index]

    def _view(
        self, view_index: int, offset: int, count: int, ncomp: int, dtype: np.dtype
    ) -> np.ndarray:
        view = self.item("bufferViews", view_index)
        b = view.get("buffer")
        if not isinstance(b, int) or not 0 <= b < len(self.buffers):
            raise self.fail(f"bufferView {view_index} refers to missing buffer {b!r}")
        buf = self.buffers[b]
        elem = ncomp * dtype.itemsize
        stride = int(view.get("byteStride", 0)) or elem
        start = int(view.get("byteOffset", 0)) + offset
        need = (count - 1) * stride + elem if count else 0
        view_len = int(view.get("byteLength", 0))
        if offset + need > view_len or start + need > len(buf):
            raise self.fail(
                f"bufferView {view_index} is too short: {count} elements of {elem} bytes "
                f"(stride {stride}) from byte {offset} need {need}, it has {view_len - offset}"
            )
        if count == 0:
            return np.zeros((0, ncomp), dtype=dtype)
        return np.ndarray(
            (count, ncomp), dtype=dtype, buffer=buf, offset=start, strides=(stride, dtype.itemsize)
        ).copy()

    def accessor(self, index: Any) -> np.ndarray:
        """(count,) for SCALAR, (count, n) for VECn, (count, n, n) for MATn; float64 unless the
        accessor holds (unnormalized) integers."""
        acc = self.item("accessors", index)
        ctype, atype = acc.get("componentType"), acc.get("type")
        if ctype not in _COMPONENTS or atype not in _TYPES:
            raise self.fail(f"accessor {index} has componentType {ctype!r} / type {atype!r}")
        dtype, ncomp, count = _COMPONENTS[ctype], _TYPES[atype], int(acc.get("count", 0))
        if "bufferView" in acc:
            out = self._view(acc["bufferView"], int(acc.get("byteOffset", 0)), count, ncomp, dtype)
        else:
            out = np.zeros((count, ncomp), dtype=dtype)
        sparse = acc.get("sparse")
        if sparse:
            n = int(sparse["count"])
            ind = sparse["indices"]
            idx = self._view(
                ind["bufferView"],
                int(ind.get("byteOffset", 0)),
                n,
                1,
                _COMPONENTS[ind["componentType"]],
            )[:, 0].astype(np.int64)
            val = sparse["values"]
            vals = self._view(val["bufferView"], int(val.get("byteOffset", 0)), n, ncomp, dtype)
            if idx.size and (idx.min() < 0 or idx.max() >= count):
                raise self.fail(f"accessor {index} has sparse indices outside 0..{count - 1}")
            out[idx] = vals
        if dtype.kind == "f":
            out = out.astype(np.float64)
        elif acc.get("normalized"):
            out = np.maximum(out.astype(np.float64) / _NORMALIZE[ctype], -1.0)
        if atype.startswith("MAT"):
            n = int(atype[3])
            return np.swapaxes(out.reshape(count, n, n), 1, 2)  # glTF stores column-major
        return out[:, 0] if ncomp == 1 else out


def _parse(path: Path, doc: dict[str, Any], bin_chunk: bytes | None) -> Gltf:
    try:
        return _parse_doc(path, doc, bin_chunk)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        problem = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise ClipFormatError(
            f"file {path.name}: malformed glTF content ({problem}); copy or export the "
            "sequence again"
        ) from exc


def _parse_doc(path: Path, doc: dict[str, Any], bin_chunk: bytes | None) -> Gltf:
    r = _Reader(path, doc, bin_chunk)
    nodes = [_node(r, i, n) for i, n in enumerate(doc.get("nodes", []))]
    parents = np.full(len(nodes), -1, dtype=np.int64)
    for i, n in enumerate(nodes):
        for c in n.children:
            if not 0 <= c < len(nodes) or c == i:
                raise r.fail(f"node {i} has an invalid child {c}")
            if parents[c] != -1:
                raise r.fail(f"node {c} has two parents ({parents[c]} and {i})")
            parents[c] = i
    names, seen = [], {}
    for i, n in enumerate(nodes):
        key = n.name or f"node{i}"
        if key in seen:
            key = f"{key}#{i}"
        seen[key] = i
        names.append(key)
    skins = []
    for i, s in enumerate(doc.get("skins", [])):
        joints = tuple(int(j) for j in s.get("joints", []))
        if any(not 0 <= j < len(nodes) for j in joints):
            raise r.fail(f"skin {i} lists a joint that is not a node")
        ibm = r.accessor(s["inverseBindMatrices"]) if "inverseBindMatrices" in s else None
        skins.append(Skin(s.get("name", f"skin{i}"), joints, s.get("skeleton"), ibm))
    animations = [_animation(r, i, a, len(nodes)) for i, a in enumerate(doc.get("animations", []))]
    meshes = [_mesh(r, i, m) for i, m in enumerate(doc.get("meshes", []))]
    for i, n in enumerate(nodes):
        if n.mesh is not None and not 0 <= n.mesh < len(meshes):
            raise r.fail(f"node {i} refers to mesh {n.mesh}, which does not exist")
    gltf = Gltf(path, doc, nodes, parents, tuple(names), skins, animations, meshes, r.buffers)
    _order(gltf)  # raises on cycles
    return gltf


def _node(r: _Reader, i: int, raw: dict[str, Any]) -> Node:
    try:
        t = np.array(raw.get("translation", (0.0, 0.0, 0.0)), dtype=np.float64).reshape(3)
        q = np.array(raw.get("rotation", (0.0, 0.0, 0.0, 1.0)), dtype=np.float64).reshape(4)
        s = np.array(raw.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64).reshape(3)
        m = raw.get("matrix")
        matrix = None if m is None else np.array(m, dtype=np.float64).reshape(4, 4).T
    except (ValueError, TypeError) as exc:
        raise r.fail(f"node {i} has a malformed transform ({exc})") from exc
    if matrix is not None and not np.allclose(matrix, np.eye(4)):
        # glTF: animated nodes use TRS; decompose so channels can override single parts.
        t, q, s = decompose_matrix(matrix)
    else:
        matrix = None
    return Node(
        raw.get("name", ""),
        t,
        q / max(np.linalg.norm(q), 1e-12),
        s,
        matrix,
        tuple(int(c) for c in raw.get("children", [])),
        raw.get("mesh"),
        raw.get("skin"),
    )


def _animation(r: _Reader, i: int, raw: dict[str, Any], num_nodes: int) -> Animation:
    samplers, channels = raw.get("samplers", []), []
    for c in raw.get("channels", []):
        target = c.get("target", {})
        path, node = target.get("path"), target.get("node")
        if path not in _PATH_WIDTH or node is None:
            continue  # morph-target weights or pointer extensions: not needed
        if not 0 <= node < num_nodes:
            raise r.fail(f"animation {i} targets node {node}, which does not exist")
        sampler_index = c.get("sampler")
        if not isinstance(sampler_index, int) or not 0 <= sampler_index < len(samplers):
            raise r.fail(f"animation {i} channel refers to missing sampler {sampler_index!r}")
        sampler = samplers[sampler_index]
        interp = sampler.get("interpolation", "LINEAR")
        if interp not in ("LINEAR", "STEP"):
            raise ClipFormatError(
                f"file {r.name}: animation {i} uses {interp} interpolation, only LINEAR and STEP "
                "are read; re-export the sequence with sampled linear keyframes"
            )
        times = r.accessor(sampler.get("input")).astype(np.float64).reshape(-1)
        values = r.accessor(sampler.get("output")).astype(np.float64)
        values = values.reshape(len(values), -1)
        if len(times) == 0 or len(values) != len(times):
            raise r.fail(
                f"animation {i} sampler {sampler_index} has {len(times)} times and "
                f"{len(values)} values"
            )
        if values.shape[1] != _PATH_WIDTH[path]:
            raise r.fail(f"animation {i} {path} values have {values.shape[1]} components")
        if np.any(np.diff(times) < 0):
            raise r.fail(f"animation {i} sampler {sampler_index} times are not increasing")
        channels.append(Channel(int(node), path, interp, times, values))
    return Animation(raw.get("name", f"animation{i}"), channels)


def _mesh(r: _Reader, i: int, raw: dict[str, Any]) -> Mesh:
    prims = []
    for p in raw.get("primitives", []):
        mode = p.get("mode", 4)
        attrs = p.get("attributes", {})
        if mode not in (4, 5, 6) or "POSITION" not in attrs:
            continue  # points / lines: no surface
        pos = r.accessor(attrs["POSITION"]).astype(np.float64).reshape(-1, 3)
        if "indices" in p:
            idx = r.accessor(p["indices"]).astype(np.int64).reshape(-1)
        else:
            idx = np.arange(len(pos), dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= len(pos)):
            raise r.fail(f"mesh {i} has indices outside its {len(pos)} vertices")
        prims.append(Primitive(pos, _triangles(idx, mode)))
    return Mesh(raw.get("name", f"mesh{i}"), prims)


def _triangles(idx: np.ndarray, mode: int) -> np.ndarray:
    if mode == 4:
        return idx[: len(idx) // 3 * 3].reshape(-1, 3)
    k = np.arange(max(len(idx) - 2, 0))
    if mode == 5:  # strip: flip every other triangle to keep the winding
        a, b = np.where(k % 2 == 0, k, k + 1), np.where(k % 2 == 0, k + 1, k)
        return np.stack((idx[a], idx[b], idx[k + 2]), axis=1)
    return np.stack((np.full_like(k, idx[0]), idx[k + 1], idx[k + 2]), axis=1)  # fan


# ---------------------------------------------------------------------------------------------
# Transforms and quaternions
# ---------------------------------------------------------------------------------------------
def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) glTF quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)), -1),
            np.stack((2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)), -1),
            np.stack((2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)), -1),
        ),
        axis=-2,
    )


def matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (w, x, y, z), w >= 0."""
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    cand = np.stack(
        (
            np.stack((1 + m00 + m11 + m22, R[..., 2, 1] - R[..., 1, 2],
                      R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]), -1),
            np.stack((R[..., 2, 1] - R[..., 1, 2], 1 + m00 - m11 - m22,
                      R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]), -1),
            np.stack((R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0],
                      1 - m00 + m11 - m22, R[..., 1, 2] + R[..., 2, 1]), -1),
            np.stack((R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0],
                      R[..., 1, 2] + R[..., 2, 1], 1 - m00 - m11 + m22), -1),
        ),
        axis=-2,
    )  # fmt: skip
    best = np.argmax(np.stack((m00 + m11 + m22, m00, m11, m22), -1), axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def trs_matrix(t: np.ndarray, q_xyzw: np.ndarray, s: np.ndarray) -> np.ndarray:
    """T @ R @ S as (..., 4, 4) from (..., 3), (..., 4) xyzw and (..., 3)."""
    t, q, s = np.asarray(t, float), np.asarray(q_xyzw, float), np.asarray(s, float)
    shape = np.broadcast_shapes(t.shape[:-1], q.shape[:-1], s.shape[:-1])
    out = np.zeros((*shape, 4, 4))
    out[..., :3, :3] = quat_xyzw_to_matrix(q) * s[..., None, :]
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def polar_rotation(M: np.ndarray) -> np.ndarray:
    """Nearest rotation (..., 3, 3) to each linear part M = R @ S (S symmetric)."""
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, -1] *= d[..., None]
    return U @ Vt


def decompose_matrix(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(4, 4) -> translation, quaternion xyzw, scale (assumes no shear)."""
    lin = M[:3, :3]
    s = np.linalg.norm(lin, axis=0)
    if np.linalg.det(lin) < 0:
        s[0] = -s[0]
    w, x, y, z = matrix_to_quat_wxyz(lin / s)
    return M[:3, 3].copy(), np.array([x, y, z, w]), s


def slerp(q0: np.ndarray, q1: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Shortest-path spherical interpolation of (..., 4) quaternions (any component order)."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    alpha = np.asarray(alpha, float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    near = sin < 1e-6
    safe = np.where(near, 1.0, sin)
    w0 = np.where(near, 1.0 - alpha, np.sin((1.0 - alpha) * theta) / safe)
    w1 = np.where(near, alpha, np.sin(alpha * theta) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def to_zup_points(p: np.ndarray, unit: str = "cm") -> np.ndarray:
    """(..., 3) glTF points in ``unit`` -> robot world (Z-up, metres): s * (z, x, y)."""
    return UNIT_SCALE[_unit(unit)] * (np.asarray(p, float) @ YUP_TO_ZUP.T)


def to_zup_rotations(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) glTF rotations -> the same rotations in the robot world frame."""
    return YUP_TO_ZUP @ R @ YUP_TO_ZUP.T


def _unit(unit: str) -> str:
    if unit not in UNIT_SCALE:
        raise ClipFormatError(f"unit {unit!r} is not one of {tuple(UNIT_SCALE)}; pass cm, m or mm")
    return unit


# ---------------------------------------------------------------------------------------------
# Animation sampling
# ---------------------------------------------------------------------------------------------
def _order(gltf: Gltf) -> list[int]:
    """Nodes parents-first; raises on cycles."""
    children: list[list[int]] = [[] for _ in gltf.nodes]
    for i, p in enumerate(gltf.parents):
        if p >= 0:
            children[p].append(i)
    order = [i for i in range(len(gltf.nodes)) if gltf.parents[i] < 0]
    k = 0
    while k < len(order):
        order.extend(children[order[k]])
        k += 1
    if len(order) != len(gltf.nodes):
        raise ClipFormatError(
            f"file {gltf.path.name}: the node hierarchy has a cycle; copy or export it again"
        )
    return order


def _compose(gltf: Gltf, local: np.ndarray) -> np.ndarray:
    """(N, T, 4, 4) local -> global transforms: global = parent_global @ local."""
    out = np.empty_like(local)
    for i in _order(gltf):
        p = gltf.parents[i]
        out[i] = local[i] if p < 0 else out[p] @ local[i]
    return out


def get_animation(gltf: Gltf, animation: int | str | None = None) -> Animation:
    """One animation by index or name; ``None`` merges: animation 0 plus every later one that
    animates only nodes not animated yet (exporters often write one animation per object:
    skeleton, chair, ...; a later take of the same nodes is skipped)."""
    if not gltf.animations:
        raise ClipFormatError(
            f"file {gltf.path.name} has no animation; pass a HUMOTO sequence (animated) .glb"
        )
    if animation is None:
        if len(gltf.animations) == 1:
            return gltf.animations[0]
        channels: list[Channel] = []
        names, taken = [], set()
        for a in gltf.animations:
            nodes = {c.node for c in a.channels}
            if nodes and not nodes & taken:
                channels += a.channels
                names.append(a.name)
                taken |= nodes
        return Animation("+".join(names), channels)
    if isinstance(animation, str):
        for a in gltf.animations:
            if a.name == animation:
                return a
        raise ClipFormatError(
            f"file {gltf.path.name} has no animation {animation!r}; it has "
            f"{[a.name for a in gltf.animations]}"
        )
    if not 0 <= animation < len(gltf.animations):
        raise ClipFormatError(
            f"file {gltf.path.name}: animation {animation} out of range "
            f"(it has {len(gltf.animations)})"
        )
    return gltf.animations[animation]


def sample_times(gltf: Gltf, fps: float = 30.0, animation: int | str | None = None) -> np.ndarray:
    """Sample times ``start + k / fps`` covering the animation (last one <= its end)."""
    if fps <= 0:
        raise ClipFormatError(f"fps {fps} must be > 0")
    anim = get_animation(gltf, animation)
    start, end = anim.start, anim.end
    n = int(np.floor((end - start) * fps + 1e-6)) + 1
    return start + np.arange(n) / fps


def _eval_channel(ch: Channel, t: np.ndarray) -> np.ndarray:
    times, values = ch.times, ch.values
    if len(times) == 1:
        return np.repeat(values[:1], len(t), axis=0)
    if ch.interpolation == "STEP":
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        return values[i]
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    dt = times[i + 1] - times[i]
    alpha = np.clip((t - times[i]) / np.where(dt > 0, dt, 1.0), 0.0, 1.0)
    alpha = np.where(dt > 0, alpha, 1.0)
    if ch.path == "rotation":
        return slerp(values[i], values[i + 1], alpha)
    return values[i] + alpha[:, None] * (values[i + 1] - values[i])


def sample_local(gltf: Gltf, times: np.ndarray, animation: int | str | None = None) -> np.ndarray:
    """(num_nodes, T, 4, 4) local transforms at ``times`` (unanimated nodes stay at rest)."""
    anim = get_animation(gltf, animation)
    T = len(times)
    trs = {
        "translation": np.stack([np.broadcast_to(n.translation, (T, 3)) for n in gltf.nodes]),
        "rotation": np.stack([np.broadcast_to(n.rotation, (T, 4)) for n in gltf.nodes]),
        "scale": np.stack([np.broadcast_to(n.scale, (T, 3)) for n in gltf.nodes]),
    }
    for part in trs.values():
        part.setflags(write=True)
    for ch in anim.channels:
        trs[ch.path][ch.node] = _eval_channel(ch, np.asarray(times, float))
    return trs_matrix(trs["translation"], trs["rotation"], trs["scale"])


def sample_animation(
    gltf: Gltf, fps: float = 30.0, animation: int | str | None = None
) -> dict[str, np.ndarray]:
    """Global (T, 4, 4) transforms (file axes and units) of every node at ``fps``.

    Translation and scale are interpolated linearly, rotations (glTF xyzw quaternions) by
    shortest-path slerp, STEP samplers hold their key; then global = parent_global @ local.
    Keys are ``gltf.node_names``; times are :func:`sample_times`.
    """
    times = sample_times(gltf, fps, animation)
    g = _compose(gltf, sample_local(gltf, times, animation))
    return {name: g[i] for i, name in enumerate(gltf.node_names)}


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
        self, names: Sequence[str] | None = None, frames: int | None = None, **extra: Any
    ) -> Any:
        """The retargeter's ``KeypointTrack`` (imported lazily from ``retarget.ik``) with the
        keypoints ``names`` (default all) and the first ``frames`` frames (default all)."""
        from contactmimic.retarget.ik import KeypointTrack

        names = self.names if names is None else tuple(names)
        idx = [self.index(n) for n in names]
        pos = self.positions[: frames if frames is not None else len(self.positions), idx]
        return KeypointTrack(fps=self.fps, names=names, positions=pos, **extra)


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
        centre = positions[0, names.index("pelvis")].copy()
        centre[2] = 0.0
        positions = scale_about(positions, scale, centre)
    return HumanKeypoints(
        float(fps), names, positions, tuple(joints[k] for k in names), unit, scale, centre
    )


def scale_about(p: np.ndarray, scale: float, centre: np.ndarray) -> np.ndarray:
    """Uniform scaling of (..., 3) points about ``centre``."""
    return centre + scale * (np.asarray(p, float) - centre)


# ---------------------------------------------------------------------------------------------
# Objects
# ---------------------------------------------------------------------------------------------
def object_nodes(
    gltf: Gltf, animation: int | str | None = None, include_static: bool = False
) -> list[int]:
    """Nodes with a (non-skinned) mesh that are not skeleton joints and that move: the node or
    one of its ancestors is animated (every such node with ``include_static``)."""
    animated: set[int] = set()
    if gltf.animations and not include_static:
        animated = {c.node for c in get_animation(gltf, animation).channels}
    joints = gltf.joint_nodes()
    out = []
    for i, n in enumerate(gltf.nodes):
        if n.mesh is None or n.skin is not None or i in joints:
            continue
        if include_static:
            out.append(i)
            continue
        j = i
        while j >= 0 and j not in animated:
            j = int(gltf.parents[j])
        if j >= 0:
            out.append(i)
    return out


def poses_from_globals(G: np.ndarray, unit: str = "cm") -> np.ndarray:
    """(T, 4, 4) file-frame transforms -> (T, 7) robot-world pose: position (m) + quat wxyz.

    The rotation is the polar (scale-free) part; quaternion signs are made continuous."""
    pos = to_zup_points(G[:, :3, 3], unit)
    quat = matrix_to_quat_wxyz(to_zup_rotations(polar_rotation(G[:, :3, :3])))
    for t in range(1, len(quat)):
        if np.dot(quat[t], quat[t - 1]) < 0:
            quat[t] = -quat[t]
    return np.concatenate((pos, quat), axis=1)


def object_tracks(
    gltf: Gltf,
    fps: float = 30.0,
    *,
    unit: str = "cm",
    animation: int | str | None = None,
    include_static: bool = False,
    globals_: Mapping[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Object node name -> (T, 7) pose (position m + quaternion wxyz, robot world frame).

    The pose maps :func:`object_mesh` vertices to the world: ``world = R(q) @ v + p``."""
    if globals_ is None:
        globals_ = sample_animation(gltf, fps, animation)
    return {
        gltf.node_names[i]: poses_from_globals(globals_[gltf.node_names[i]], unit)
        for i in object_nodes(gltf, animation, include_static)
    }


def object_mesh(
    gltf: Gltf,
    node: int | str,
    *,
    unit: str = "cm",
    reference: np.ndarray | None = None,
) -> Any:
    """The node's mesh as a ``trimesh.Trimesh`` in its pose frame, robot axes, metres.

    All primitives are concatenated in order; ``mesh.metadata["face_primitive"]`` gives each
    face's primitive index (for part maps). The node's global scale (from ``reference``, its
    (4, 4) global transform, default the rest pose) is baked into the vertices, so that with
    the :func:`object_tracks` pose, ``world = R(q) @ v + p``."""
    import trimesh

    i = gltf.node_index(node)
    n = gltf.nodes[i]
    if n.mesh is None:
        raise ClipFormatError(f"file {gltf.path.name}: node {gltf.node_names[i]!r} has no mesh")
    mesh = gltf.meshes[n.mesh]
    if not mesh.primitives:
        raise ClipFormatError(
            f"file {gltf.path.name}: mesh {mesh.name!r} of node {gltf.node_names[i]!r} has no "
            "triangle primitives"
        )
    G = gltf.rest_globals()[i] if reference is None else np.asarray(reference, float)
    lin = G[:3, :3]
    stretch = polar_rotation(lin).T @ lin  # lin = R @ stretch, in the node frame
    verts, faces, prim, offset = [], [], [], 0
    for k, p in enumerate(mesh.primitives):
        verts.append(p.positions)
        faces.append(p.faces + offset)
        prim.append(np.full(len(p.faces), k, dtype=np.int64))
        offset += len(p.positions)
    v = np.concatenate(verts) @ stretch.T
    out = trimesh.Trimesh(
        vertices=to_zup_points(v, unit), faces=np.concatenate(faces), process=False
    )
    out.metadata["face_primitive"] = np.concatenate(prim)
    out.metadata["name"] = gltf.node_names[i]
    return out


# ---------------------------------------------------------------------------------------------
# Resampling
# ---------------------------------------------------------------------------------------------
def resample_count(num_frames: int, fps_in: float, fps_out: float) -> int:
    """Frames at ``fps_out`` that fit in the span of ``num_frames`` frames at ``fps_in``."""
    return int(np.floor((num_frames - 1) / fps_in * fps_out + 1e-6)) + 1


def _resample_index(num_frames: int, fps_in: float, fps_out: float):
    t = np.arange(resample_count(num_frames, fps_in, fps_out)) / fps_out * fps_in
    i = np.clip(np.floor(t + 1e-9).astype(np.int64), 0, max(num_frames - 2, 0))
    alpha = np.clip(t - i, 0.0, 1.0) if num_frames > 1 else np.zeros_like(t)
    return i, np.minimum(i + 1, num_frames - 1), alpha


def resample_linear(values: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Linear interpolation along axis 0 from ``fps_in`` to ``fps_out`` (same start time)."""
    values = np.asarray(values, float)
    i, j, alpha = _resample_index(len(values), fps_in, fps_out)
    a = alpha.reshape(-1, *([1] * (values.ndim - 1)))
    return values[i] + a * (values[j] - values[i])


def resample_poses(poses: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """(T, 7) position + quaternion wxyz: positions linear, quaternions slerp."""
    poses = np.asarray(poses, float)
    i, j, alpha = _resample_index(len(poses), fps_in, fps_out)
    pos = resample_linear(poses[:, :3], fps_in, fps_out)
    quat = slerp(poses[i, 3:], poses[j, 3:], alpha)
    for t in range(1, len(quat)):
        if np.dot(quat[t], quat[t - 1]) < 0:
            quat[t] = -quat[t]
    return np.concatenate((pos, quat), axis=1)


# ---------------------------------------------------------------------------------------------
# Part maps
# ---------------------------------------------------------------------------------------------
PartSpec = list[int | tuple[int, int]]


def load_part_map(path: str | Path) -> dict[str, dict[str, PartSpec]]:
    """Read a part map: ``{object node name: {part name: [items]}}``.

    An item is a primitive index (``2``) or a half-open face range ``[start, stop)`` into the
    object's concatenated faces (``[0, 120]``). Top-level keys starting with ``_`` are
    comments. Objects absent from the map get the single part ``"surface"``."""
    path = Path(path)
    where = f"part map {path}"
    fix = "see docs/humoto.md for the part-map format"
    if not path.is_file():
        raise ClipFormatError(f"{where} does not exist; {fix}")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ClipFormatError(f"{where} is not valid JSON ({exc}); {fix}") from exc
    if not isinstance(doc, dict):
        raise ClipFormatError(f"{where} must be a JSON object of objects; {fix}")
    out: dict[str, dict[str, PartSpec]] = {}
    for obj, parts in doc.items():
        if obj.startswith("_"):
            continue
        if not isinstance(parts, dict) or not parts:
            raise ClipFormatError(f"{where}: object {obj!r} must map part names to lists; {fix}")
        out[obj] = {}
        for part, items in parts.items():
            if not isinstance(items, list) or not items:
                raise ClipFormatError(f"{where}: {obj}.{part} must be a non-empty list; {fix}")
            spec: PartSpec = []
            for it in items:
                if isinstance(it, int) and not isinstance(it, bool) and it >= 0:
                    spec.append(it)
                elif (
                    isinstance(it, list)
                    and len(it) == 2
                    and all(isinstance(x, int) and not isinstance(x, bool) for x in it)
                    and 0 <= it[0] < it[1]
                ):
                    spec.append((it[0], it[1]))
                else:
                    raise ClipFormatError(
                        f"{where}: {obj}.{part} item {it!r} is neither a primitive index nor a "
                        f"face range [start, stop); {fix}"
                    )
            out[obj][part] = spec
    return out


def part_faces(
    mesh: Any, parts: Mapping[str, PartSpec] | None = None, where: str = "part map"
) -> dict[str, np.ndarray]:
    """Part name -> face indices of ``mesh`` (from :func:`object_mesh`). ``None`` -> one
    ``"surface"`` part with every face. Parts may not overlap; uncovered faces get no part."""
    num_faces = len(mesh.faces)
    if not parts:
        return {DEFAULT_PART: np.arange(num_faces)}
    prim = np.asarray(mesh.metadata.get("face_primitive", np.zeros(num_faces, np.int64)))
    owner = np.full(num_faces, -1, dtype=np.int64)
    out = {}
    for k, (part, spec) in enumerate(parts.items()):
        sel = np.zeros(num_faces, dtype=bool)
        for it in spec:
            if isinstance(it, tuple):
                if it[1] > num_faces:
                    raise ClipFormatError(
                        f"{where}: part {part!r} face range {list(it)} exceeds the mesh's "
                        f"{num_faces} faces; fix the range"
                    )
                sel[it[0] : it[1]] = True
            else:
                if it > prim.max(initial=-1):
                    raise ClipFormatError(
                        f"{where}: part {part!r} names primitive {it}, the mesh has "
                        f"{prim.max(initial=-1) + 1}; fix the index"
                    )
                sel |= prim == it
        clash = sel & (owner >= 0)
        if clash.any():
            other = list(parts)[int(owner[np.argmax(clash)])]
            raise ClipFormatError(
                f"{where}: parts {other!r} and {part!r} share faces (e.g. face "
                f"{int(np.argmax(clash))}); make the parts disjoint"
            )
        owner[sel] = k
        out[part] = np.flatnonzero(sel)
    return out
