"""glTF 2.0 reading with pygltflib (the maintained glTF reader of the Python ecosystem): it
parses the GLB container and the JSON document (nodes, skins, animations, meshes, accessors,
buffer views); this module checks what pygltflib accepts silently (the GLB header, version
and chunk bounds of a truncated file), decodes accessor data into NumPy arrays (pygltflib
exposes the binary blob and the accessor descriptions, not decoded arrays: strides, sparse
values and normalized integers are applied here) and builds a ``Gltf``.

Every problem with the input file is a one-line
:class:`~contactmimic.errors.ClipFormatError` that names the file and the fix.
"""

from __future__ import annotations

import base64
import json
import struct
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib

from contactmimic.errors import ClipFormatError
from contactmimic.retarget.gltf_math import decompose_matrix
from contactmimic.retarget.gltf_types import (
    Animation,
    Channel,
    Gltf,
    Mesh,
    Node,
    Primitive,
    Skin,
    _order,
)

_FIX = "pass a HUMOTO sequence .glb (glTF 2.0 binary)"
_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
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


def _get(obj: object, key: str, default: object = None) -> Any:  # Any: the file's value
    """A pygltflib property (None where the file leaves it out) or ``default``."""
    value = getattr(obj, key, None)
    return default if value is None else value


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
        doc = _load(name, lambda: pygltflib.GLTF2.from_json(data.decode("utf-8")))
        return _parse(path, doc, None)
    _check_container(data, name)
    doc = _load(name, lambda: pygltflib.GLTF2.load_from_bytes(data))
    return _parse(path, doc, doc.binary_blob())


def _check_container(data: bytes, name: str) -> None:
    """The GLB header and chunk bounds (pygltflib reads past a truncated file silently)."""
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
    offset, first = 12, None
    while offset < length:
        if offset + 8 > length:
            raise ClipFormatError(
                f"file {name} is truncated inside a chunk header at byte {offset}; "
                "copy or export the sequence again"
            )
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        first = chunk_type if first is None else first
        stop = offset + 8 + chunk_len
        if stop > length:
            raise ClipFormatError(
                f"file {name} is truncated: a chunk needs bytes {offset + 8}..{stop} of "
                f"{length}; copy or export the sequence again"
            )
        offset = stop + (-stop % 4)  # chunks are 4-byte aligned
    if first != _CHUNK_JSON:
        raise ClipFormatError(f"file {name} is not a valid GLB (first chunk is not JSON); {_FIX}")


def _load(name: str, load: Callable[[], pygltflib.GLTF2]) -> pygltflib.GLTF2:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pygltflib warns of unknown chunks / extensions
            doc = load()
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ClipFormatError(
            f"file {name}: its glTF JSON is not valid ({str(exc).splitlines()[0]}); {_FIX}"
        ) from exc
    except (KeyError, TypeError, ValueError, AttributeError) as exc:  # pygltflib's schema
        raise ClipFormatError(
            f"file {name}: malformed glTF content ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}); copy or export the sequence again"
        ) from exc
    if not isinstance(doc, pygltflib.GLTF2):
        raise ClipFormatError(f"file {name}: its glTF JSON is not an object; {_FIX}")
    version = str(_get(_get(doc, "asset"), "version", ""))
    if not version.startswith("2"):
        raise ClipFormatError(
            f"file {name}: glTF asset version {version or 'missing'!r} is not 2.x; {_FIX}"
        )
    return doc


class _Reader:
    """Accessor decoding with bounds checks against the file's buffers."""

    def __init__(self, path: Path, doc: pygltflib.GLTF2, bin_chunk: bytes | None) -> None:
        self.name, self.doc = path.name, doc
        self.buffers: list[bytes] = []
        for i, buf in enumerate(_get(doc, "buffers", [])):
            uri = _get(buf, "uri")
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
            need = int(_get(buf, "byteLength", len(blob)))
            if need > len(blob):
                raise self.fail(f"buffer {i} declares {need} bytes but has {len(blob)} (truncated)")
            self.buffers.append(blob)

    def fail(self, problem: str) -> ClipFormatError:
        return ClipFormatError(f"file {self.name}: {problem}; copy or export the sequence again")

    def item(self, key: str, index: object) -> Any:  # Any: a pygltflib property
        items = _get(self.doc, key, [])
        if not isinstance(index, int) or not 0 <= index < len(items):
            raise self.fail(f"{key} index {index!r} is out of range (the file has {len(items)})")
        return items[index]

    def _view(
        self, view_index: int, offset: int, count: int, ncomp: int, dtype: np.dtype
    ) -> np.ndarray:
        view = self.item("bufferViews", view_index)
        b = _get(view, "buffer")
        if not isinstance(b, int) or not 0 <= b < len(self.buffers):
            raise self.fail(f"bufferView {view_index} refers to missing buffer {b!r}")
        buf = self.buffers[b]
        elem = ncomp * dtype.itemsize
        stride = int(_get(view, "byteStride", 0)) or elem
        start = int(_get(view, "byteOffset", 0)) + offset
        need = (count - 1) * stride + elem if count else 0
        view_len = int(_get(view, "byteLength", 0))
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

    def accessor(self, index: object) -> np.ndarray:
        """(count,) for SCALAR, (count, n) for VECn, (count, n, n) for MATn; float64 unless the
        accessor holds (unnormalized) integers."""
        acc = self.item("accessors", index)
        ctype, atype = _get(acc, "componentType"), _get(acc, "type")
        if ctype not in _COMPONENTS or atype not in _TYPES:
            raise self.fail(f"accessor {index} has componentType {ctype!r} / type {atype!r}")
        dtype, ncomp, count = _COMPONENTS[ctype], _TYPES[atype], int(_get(acc, "count", 0))
        if _get(acc, "bufferView") is not None:
            out = self._view(acc.bufferView, int(_get(acc, "byteOffset", 0)), count, ncomp, dtype)
        else:
            out = np.zeros((count, ncomp), dtype=dtype)
        sparse = _get(acc, "sparse")
        if sparse:
            n = int(sparse.count)
            ind = sparse.indices
            idx = self._view(
                ind.bufferView,
                int(_get(ind, "byteOffset", 0)),
                n,
                1,
                _COMPONENTS[ind.componentType],
            )[:, 0].astype(np.int64)
            val = sparse.values
            vals = self._view(val.bufferView, int(_get(val, "byteOffset", 0)), n, ncomp, dtype)
            if idx.size and (idx.min() < 0 or idx.max() >= count):
                raise self.fail(f"accessor {index} has sparse indices outside 0..{count - 1}")
            out[idx] = vals
        if dtype.kind == "f":
            out = out.astype(np.float64)
        elif _get(acc, "normalized"):
            out = np.maximum(out.astype(np.float64) / _NORMALIZE[ctype], -1.0)
        if atype.startswith("MAT"):
            n = int(atype[3])
            return np.swapaxes(out.reshape(count, n, n), 1, 2)  # glTF stores column-major
        return out[:, 0] if ncomp == 1 else out


def _parse(path: Path, doc: pygltflib.GLTF2, bin_chunk: bytes | None) -> Gltf:
    try:
        return _parse_doc(path, doc, bin_chunk)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        problem = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise ClipFormatError(
            f"file {path.name}: malformed glTF content ({problem}); copy or export the "
            "sequence again"
        ) from exc


def _parse_doc(path: Path, doc: pygltflib.GLTF2, bin_chunk: bytes | None) -> Gltf:
    r = _Reader(path, doc, bin_chunk)
    nodes = [_node(r, i, n) for i, n in enumerate(_get(doc, "nodes", []))]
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
    for i, s in enumerate(_get(doc, "skins", [])):
        joints = tuple(int(j) for j in _get(s, "joints", []))
        if any(not 0 <= j < len(nodes) for j in joints):
            raise r.fail(f"skin {i} lists a joint that is not a node")
        ibm_index = _get(s, "inverseBindMatrices")
        ibm = r.accessor(ibm_index) if ibm_index is not None else None
        skins.append(Skin(_get(s, "name", f"skin{i}"), joints, _get(s, "skeleton"), ibm))
    animations = [
        _animation(r, i, a, len(nodes)) for i, a in enumerate(_get(doc, "animations", []))
    ]
    meshes = [_mesh(r, i, m) for i, m in enumerate(_get(doc, "meshes", []))]
    for i, n in enumerate(nodes):
        if n.mesh is not None and not 0 <= n.mesh < len(meshes):
            raise r.fail(f"node {i} refers to mesh {n.mesh}, which does not exist")
    gltf = Gltf(path, doc, nodes, parents, tuple(names), skins, animations, meshes, r.buffers)
    _order(gltf)  # raises on cycles
    return gltf


def _node(r: _Reader, i: int, raw: pygltflib.Node) -> Node:
    try:
        t = np.array(_get(raw, "translation", (0.0, 0.0, 0.0)), dtype=np.float64).reshape(3)
        q = np.array(_get(raw, "rotation", (0.0, 0.0, 0.0, 1.0)), dtype=np.float64).reshape(4)
        s = np.array(_get(raw, "scale", (1.0, 1.0, 1.0)), dtype=np.float64).reshape(3)
        m = _get(raw, "matrix")
        matrix = None if m is None else np.array(m, dtype=np.float64).reshape(4, 4).T
    except (ValueError, TypeError) as exc:
        raise r.fail(f"node {i} has a malformed transform ({exc})") from exc
    if matrix is not None and not np.allclose(matrix, np.eye(4)):
        # glTF: animated nodes use TRS; decompose so channels can override single parts.
        t, q, s = decompose_matrix(matrix)
    else:
        matrix = None
    return Node(
        _get(raw, "name", ""),
        t,
        q / max(float(np.linalg.norm(q)), 1e-12),
        s,
        matrix,
        tuple(int(c) for c in _get(raw, "children", [])),
        _get(raw, "mesh"),
        _get(raw, "skin"),
    )


def _animation(r: _Reader, i: int, raw: pygltflib.Animation, num_nodes: int) -> Animation:
    samplers, channels = _get(raw, "samplers", []), []
    for c in _get(raw, "channels", []):
        target = _get(c, "target")
        path, node = _get(target, "path"), _get(target, "node")
        if path not in _PATH_WIDTH or node is None:
            continue  # morph-target weights or pointer extensions: not needed
        if not 0 <= node < num_nodes:
            raise r.fail(f"animation {i} targets node {node}, which does not exist")
        sampler_index = _get(c, "sampler")
        if not isinstance(sampler_index, int) or not 0 <= sampler_index < len(samplers):
            raise r.fail(f"animation {i} channel refers to missing sampler {sampler_index!r}")
        sampler = samplers[sampler_index]
        interp = _get(sampler, "interpolation", "LINEAR")
        if interp not in ("LINEAR", "STEP"):
            raise ClipFormatError(
                f"file {r.name}: animation {i} uses {interp} interpolation, only LINEAR and STEP "
                "are read; re-export the sequence with sampled linear keyframes"
            )
        times = r.accessor(_get(sampler, "input")).astype(np.float64).reshape(-1)
        values = r.accessor(_get(sampler, "output")).astype(np.float64)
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
    return Animation(_get(raw, "name", f"animation{i}"), channels)


def _mesh(r: _Reader, i: int, raw: pygltflib.Mesh) -> Mesh:
    prims = []
    for p in _get(raw, "primitives", []):
        mode = _get(p, "mode", 4)
        position = _get(_get(p, "attributes"), "POSITION")
        if mode not in (4, 5, 6) or position is None:
            continue  # points / lines: no surface
        pos = r.accessor(position).astype(np.float64).reshape(-1, 3)
        if _get(p, "indices") is not None:
            idx = r.accessor(p.indices).astype(np.int64).reshape(-1)
        else:
            idx = np.arange(len(pos), dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= len(pos)):
            raise r.fail(f"mesh {i} has indices outside its {len(pos)} vertices")
        prims.append(Primitive(pos, _triangles(idx, mode)))
    return Mesh(_get(raw, "name", f"mesh{i}"), prims)


def _triangles(idx: np.ndarray, mode: int) -> np.ndarray:
    if mode == 4:
        return idx[: len(idx) // 3 * 3].reshape(-1, 3)
    k = np.arange(max(len(idx) - 2, 0))
    if mode == 5:  # strip: flip every other triangle to keep the winding
        a, b = np.where(k % 2 == 0, k, k + 1), np.where(k % 2 == 0, k + 1, k)
        return np.stack((idx[a], idx[b], idx[k + 2]), axis=1)
    return np.stack((np.full_like(k, idx[0]), idx[k + 1], idx[k + 2]), axis=1)  # fan
