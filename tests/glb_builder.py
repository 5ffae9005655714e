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
