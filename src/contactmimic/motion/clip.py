"""Motion clip format v1: one reference motion of the G1 as a compressed ``.npz`` file.

All positions are world-frame metres (Z up), quaternions are (w, x, y, z), bodies are in
MuJoCo's depth-first order of the robot model (the world body excluded) and frames are sampled
at ``fps`` (50 for the shipped clips). ``docs/data.md`` documents every key.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from contactmimic.errors import ClipFormatError

FORMAT_VERSION = 1
NUM_G1_JOINTS = 29
QUAT_TOLERANCE = 1e-3
VARIANTS = ("original", "inflated")
REGENERATE = "regenerate the clip with tools/make_stand_squat_clip.py or the retargeting pipeline"

# Float arrays: key -> trailing dims after T; a string dim means "one per name in that key".
_FLOAT_KEYS: dict[str, tuple[str | int, ...]] = {
    "joint_pos": ("joint_names",),
    "joint_vel": ("joint_names",),
    "root_pos": (3,),
    "root_quat": (4,),
    "root_lin_vel": (3,),
    "root_ang_vel": (3,),
    "body_pos_w": ("body_names", 3),
    "body_quat_w": ("body_names", 4),
    "body_lin_vel_w": ("body_names", 3),
    "body_ang_vel_w": ("body_names", 3),
}
_NAME_KEYS = ("joint_names", "body_names", "contact_body_names", "object_part_names")
REQUIRED_KEYS = ("fps", "metadata", "object_name", *_NAME_KEYS, *_FLOAT_KEYS)
OPTIONAL_KEYS = ("object_pose", "contact_labels")



def resolve_clip_path(path: str | Path) -> Path:
    """Absolute path as given, or relative to the working directory, or to the repository."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    repo = Path(__file__).resolve().parents[3]
    return repo / p

@dataclass
class MotionClip:
    """A reference motion; arrays are frame-major (T, ...), see ``docs/data.md``."""

    fps: float
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray  # (T, 29) float32, rad
    joint_vel: np.ndarray  # (T, 29) float32, rad/s
    root_pos: np.ndarray  # (T, 3) world
    root_quat: np.ndarray  # (T, 4) wxyz, world
    root_lin_vel: np.ndarray  # (T, 3) world
    root_ang_vel: np.ndarray  # (T, 3) world
    body_names: tuple[str, ...]
    body_pos_w: np.ndarray  # (T, nb, 3)
    body_quat_w: np.ndarray  # (T, nb, 4) wxyz
    body_lin_vel_w: np.ndarray  # (T, nb, 3)
    body_ang_vel_w: np.ndarray  # (T, nb, 3)
    contact_body_names: tuple[str, ...] = ()
    contact_labels: np.ndarray | None = None  # (T, nB, nParts) uint8 in {0, 1}
    object_name: str = ""
    object_part_names: tuple[str, ...] = ()
    object_pose: np.ndarray | None = None  # (T, 7) pos + quat wxyz, world
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return int(self.joint_pos.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame: (num_frames - 1) / fps."""
        return (self.num_frames - 1) / self.fps

    @property
    def contact_command(self) -> np.ndarray:
        """Per-body contact command c_{t,b} = max_p labels[t, b, p], (T, nB) uint8."""
        if self.contact_labels is None or self.contact_labels.shape[2] == 0:
            return np.zeros((self.num_frames, len(self.contact_body_names)), dtype=np.uint8)
        return self.contact_labels.max(axis=2).astype(np.uint8)

    def body_indices(self, names: Sequence[str]) -> np.ndarray:
        """Indices into ``body_names`` of the given bodies (ClipFormatError if one is absent)."""
        missing = [n for n in names if n not in self.body_names]
        if missing:
            raise ClipFormatError(
                f"clip has no body {missing[0]!r} (it has {len(self.body_names)} bodies); "
                f"{REGENERATE} from the current robot model"
            )
        return np.array([self.body_names.index(n) for n in names], dtype=np.int64)


def default_metadata(**overrides: object) -> dict[str, Any]:
    """Metadata with every v1 field present; ``overrides`` replace the defaults."""
    meta: dict[str, Any] = {
        "source": "",
        "variant": "original",
        "inflation_m": 0.0,
        "format_version": FORMAT_VERSION,
        "description": "",
    }
    meta.update(overrides)
    return meta


QUANTUM_POSE = 2.0**-16
"""Grid of positions, angles and quaternion components of a quantized clip (1.5e-5)."""
QUANTUM_VELOCITY = 2.0**-12
"""Grid of velocities of a quantized clip (2.4e-4 m/s or rad/s)."""


def quantize_arrays(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The float32 arrays rounded to a fixed grid (velocities to QUANTUM_VELOCITY, all
    else to QUANTUM_POSE). Float noise below the grid does not compress; without it the
    npz is about half the size, and the rounding stays far below what tracking resolves."""
    out = dict(arrays)
    for key, value in arrays.items():
        if value.dtype == np.float32:
            q = QUANTUM_VELOCITY if "vel" in key else QUANTUM_POSE
            out[key] = (np.round(value.astype(np.float64) / q) * q).astype(np.float32)
    return out


def save_clip(clip: MotionClip, path: str | Path, quantize: bool = False) -> Path:
    """Validate ``clip`` and write it as a compressed npz (format v1). Returns the path.
    ``quantize``: round the float arrays first (:func:`quantize_arrays`)."""
    path = Path(path)
    arrays = _to_arrays(clip)
    if quantize:
        arrays = quantize_arrays(arrays)
    _from_arrays(arrays, f"clip {path} (not written)")
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:  # a file object keeps numpy from appending ".npz"
        np.savez_compressed(f, **arrays)  # type: ignore[arg-type]  # numpy's stub: a key
        # of **arrays could be allow_pickle
    return path


def load_clip(path: str | Path, expected_joint_names: Sequence[str] | None = None) -> MotionClip:
    """Read and validate a v1 clip; every problem raises a one-line ClipFormatError."""
    where = f"clip {path}"
    arrays = _read_npz(Path(path), where, keys=None)
    return _from_arrays(arrays, where, expected_joint_names)


def load_clip_metadata(path: str | Path) -> dict[str, Any]:
    """The validated ``metadata`` of a clip without reading its arrays (task configs need
    the object description before the env loads the clip itself)."""
    where = f"clip {path}"
    arrays = _read_npz(Path(path), where, keys=("metadata",))
    if "metadata" not in arrays:
        raise _fail(where, "missing key 'metadata'")
    return _metadata(arrays, where)


def _read_npz(
    path: Path, where: str, keys: Sequence[str] | None
) -> dict[str, np.ndarray]:
    """The arrays ``keys`` (None: all) of an npz file, one ClipFormatError line if unreadable."""
    if not path.is_file():
        raise ClipFormatError(
            f"{where}: file not found; pass the path of an existing .npz clip or {REGENERATE}"
        )
    if not zipfile.is_zipfile(path):
        raise ClipFormatError(
            f"{where}: not an npz (zip) archive; motion clips are files written by "
            f"contactmimic.motion.clip.save_clip, {REGENERATE}"
        )
    try:
        with np.load(path, allow_pickle=False) as npz:
            wanted = npz.files if keys is None else [k for k in keys if k in npz.files]
            return {key: npz[key] for key in wanted}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ClipFormatError(f"{where}: unreadable npz ({msg}); {REGENERATE}") from exc


def _to_arrays(clip: MotionClip) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {
        "fps": np.asarray(clip.fps, dtype=np.float64),
        "metadata": np.asarray(json.dumps(clip.metadata, sort_keys=True)),
        "object_name": np.asarray(clip.object_name, dtype=np.str_),
    }
    for key in _NAME_KEYS:
        arrays[key] = np.asarray(list(getattr(clip, key)), dtype=np.str_).reshape(-1)
    for key in _FLOAT_KEYS:
        arrays[key] = np.asarray(getattr(clip, key), dtype=np.float32)
    if clip.object_pose is not None:
        arrays["object_pose"] = np.asarray(clip.object_pose, dtype=np.float32)
    if clip.contact_labels is not None:
        arrays["contact_labels"] = np.asarray(clip.contact_labels, dtype=np.uint8)
    return arrays


def _fail(where: str, problem: str, fix: str = REGENERATE) -> ClipFormatError:
    return ClipFormatError(" ".join(f"{where}: {problem}; {fix}".split()))


def _names(arrays: Mapping[str, np.ndarray], key: str, where: str) -> tuple[str, ...]:
    arr = arrays[key]
    if arr.ndim != 1 or arr.dtype.kind != "U":
        raise _fail(
            where, f"{key} must be a 1-D array of strings, got dtype {arr.dtype} shape {arr.shape}"
        )
    names = tuple(str(n) for n in arr)
    if any(not n for n in names):
        raise _fail(where, f"{key} contains an empty name")
    dup = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if dup is not None:
        raise _fail(where, f"{key} lists {dup!r} twice")
    return names


def _metadata(arrays: Mapping[str, np.ndarray], where: str) -> dict[str, Any]:
    raw = arrays["metadata"]
    if raw.ndim != 0 or raw.dtype.kind != "U":
        raise _fail(where, "metadata must be a single JSON string")
    try:
        meta = json.loads(str(raw))
    except json.JSONDecodeError as exc:
        raise _fail(where, f"metadata is not valid JSON ({exc.msg})") from exc
    if not isinstance(meta, dict):
        raise _fail(where, "metadata JSON must be an object")
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise _fail(
            where,
            f"format_version {version!r} is not supported (this code reads "
            f"version {FORMAT_VERSION})",
            "convert or regenerate the clip as v1",
        )
    if meta.get("variant", "original") not in VARIANTS:
        raise _fail(where, f"metadata variant {meta.get('variant')!r} is not one of {VARIANTS}")
    inflation = meta.get("inflation_m", 0.0)
    if not isinstance(inflation, (int, float)) or not np.isfinite(inflation) or inflation < 0:
        raise _fail(where, f"metadata inflation_m {inflation!r} must be a finite number >= 0")
    return meta


def _check_quat(arr: np.ndarray, key: str, where: str) -> None:
    err = np.abs(np.linalg.norm(arr.astype(np.float64), axis=-1) - 1.0)
    if err.size and err.max() > QUAT_TOLERANCE:
        idx = np.unravel_index(int(np.argmax(err)), err.shape)
        raise _fail(
            where,
            f"{key} is not a unit quaternion at index {tuple(map(int, idx))} "
            f"(norm off by {err.max():.3g}, tolerance {QUAT_TOLERANCE})",
            f"normalise the (w, x, y, z) quaternions or {REGENERATE}",
        )


def _float_array(
    arrays: Mapping[str, np.ndarray], key: str, shape: tuple[int, ...], shape_text: str, where: str
) -> np.ndarray:
    arr = arrays[key]
    if arr.dtype.kind not in "fiu":
        raise _fail(where, f"{key} has non-numeric dtype {arr.dtype}")
    if arr.shape != shape:
        raise _fail(where, f"{key} has shape {arr.shape}, expected {shape_text}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise _fail(
            where,
            f"{key} has a non-finite value (NaN or inf) at index {tuple(int(i) for i in bad)}",
        )
    return arr.astype(np.float32)


_JOINT_HINT = "one per G1 joint in robots/g1 JOINT_NAMES order"


def _check_joint_names(joint_names: tuple[str, ...], expected_joint_names: Sequence[str] | None,
                       where: str) -> int:
    """The number of joints a clip must have; an error when ``joint_names`` are not those."""
    expected = tuple(expected_joint_names) if expected_joint_names is not None else None
    n_joints = len(expected) if expected is not None else NUM_G1_JOINTS
    if len(joint_names) != n_joints:
        raise _fail(
            where,
            f"joint_names lists {len(joint_names)} joints, expected {n_joints} ({_JOINT_HINT})",
        )
    if expected is not None and joint_names != expected:
        i = next(i for i, (a, b) in enumerate(zip(joint_names, expected, strict=True)) if a != b)
        raise _fail(
            where,
            f"joint_names[{i}] is {joint_names[i]!r}, expected {expected[i]!r} "
            "(clips list the joints in robots/g1 JOINT_NAMES order)",
        )
    return n_joints


def _fps(fps_arr: np.ndarray, where: str) -> float:
    if fps_arr.size != 1 or fps_arr.dtype.kind not in "fiu":
        raise _fail(where, "fps must be a single number")
    fps = float(fps_arr.reshape(()))
    if not np.isfinite(fps) or fps <= 0:
        raise _fail(where, f"fps is {fps}, it must be a finite number > 0 (clips use 50)")
    return fps


def _contact_labels(labels: np.ndarray, shape: tuple[int, int, int], where: str) -> np.ndarray:
    """The contact labels as uint8, checked to be (T, bodies, parts) of 0 and 1."""
    if labels.shape != shape:
        raise _fail(
            where,
            f"contact_labels has shape {labels.shape}, expected (T, "
            f"len(contact_body_names), len(object_part_names)) = {shape}",
        )
    if labels.dtype.kind not in "biuf" or not np.all((labels == 0) | (labels == 1)):
        raise _fail(where, "contact_labels must contain only 0 and 1")
    return labels.astype(np.uint8)


def _from_arrays(
    arrays: Mapping[str, np.ndarray], where: str, expected_joint_names: Sequence[str] | None = None
) -> MotionClip:
    missing = [k for k in REQUIRED_KEYS if k not in arrays]
    if missing:
        raise _fail(where, f"missing key(s) {', '.join(missing)}")
    meta = _metadata(arrays, where)
    names = {key: _names(arrays, key, where) for key in _NAME_KEYS}
    joint_names = names["joint_names"]
    n_joints = _check_joint_names(joint_names, expected_joint_names, where)
    fps = _fps(arrays["fps"], where)

    jp = arrays["joint_pos"]
    if jp.ndim != 2:
        raise _fail(where, f"joint_pos has shape {jp.shape}, expected (T, {n_joints})")
    T = int(jp.shape[0])
    if T < 2:
        raise _fail(where, f"the clip has {T} frame(s), at least 2 are needed")

    floats: dict[str, np.ndarray] = {}
    for key, trailing in _FLOAT_KEYS.items():
        dims = [len(names[d]) if isinstance(d, str) else d for d in trailing]
        text = ", ".join(["T"] + [f"{d}" if isinstance(d, int) else f"len({d})" for d in trailing])
        arr = arrays[key]
        if key.startswith("joint_") and arr.ndim == 2 and arr.shape[1] != n_joints:
            raise _fail(
                where, f"{key} has {arr.shape[1]} columns, expected {n_joints} ({_JOINT_HINT})"
            )
        if key.startswith("body_") and arr.ndim == 3 and arr.shape[1] != dims[0]:
            raise _fail(where, f"{key} has {arr.shape[1]} bodies but body_names lists {dims[0]}")
        floats[key] = _float_array(arrays, key, (T, *dims), f"({text}) = {(T, *dims)}", where)
    _check_quat(floats["root_quat"], "root_quat", where)
    _check_quat(floats["body_quat_w"], "body_quat_w", where)

    object_name = arrays["object_name"]
    if object_name.ndim != 0 or object_name.dtype.kind != "U":
        raise _fail(where, "object_name must be a single string (empty for no object)")
    object_pose = None
    if "object_pose" in arrays:
        object_pose = _float_array(arrays, "object_pose", (T, 7), f"(T, 7) = {(T, 7)}", where)
        _check_quat(object_pose[:, 3:], "object_pose[:, 3:7]", where)

    labels = None
    if "contact_labels" in arrays:
        shape = (T, len(names["contact_body_names"]), len(names["object_part_names"]))
        labels = _contact_labels(arrays["contact_labels"], shape, where)

    return MotionClip(
        fps=fps,
        joint_names=joint_names,
        body_names=names["body_names"],
        contact_body_names=names["contact_body_names"],
        contact_labels=labels,
        object_name=str(object_name),
        object_part_names=names["object_part_names"],
        object_pose=object_pose,
        metadata=meta,
        **floats,
    )
