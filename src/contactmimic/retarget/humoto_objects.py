"""HUMOTO objects: the animated mesh nodes of a sequence as (T, 7) robot-world pose tracks
and ``trimesh`` meshes, and part maps that split an object mesh into semantic parts."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from contactmimic.errors import ClipFormatError
from contactmimic.retarget.gltf_anim import get_animation, sample_animation
from contactmimic.retarget.gltf_math import (
    matrix_to_quat_wxyz,
    polar_rotation,
    to_zup_points,
    to_zup_rotations,
)
from contactmimic.retarget.gltf_types import Gltf

if TYPE_CHECKING:
    import trimesh

DEFAULT_PART: str = "surface"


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
) -> trimesh.Trimesh:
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
    mesh: trimesh.Trimesh, parts: Mapping[str, PartSpec] | None = None, where: str = "part map"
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
