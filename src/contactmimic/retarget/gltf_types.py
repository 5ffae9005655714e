"""The parsed glTF 2.0 file (``Gltf``: nodes, skins, animations, meshes) and its node
hierarchy (parents-first order, local -> global composition)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from contactmimic.errors import ClipFormatError
from contactmimic.retarget.gltf_math import trs_matrix

if TYPE_CHECKING:
    import pygltflib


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
    document: pygltflib.GLTF2
    """The pygltflib ``GLTF2`` document (every property of the file, extras included)."""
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
# Node hierarchy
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
