"""A HUMOTO object mesh as a simulated object: each semantic part becomes oriented boxes
fitted to its connected pieces, the whole an :class:`~contactmimic.objects.parts.ObjectCfg`.

Why fitted boxes, not convex mesh pieces: every consumer of an object in this project works
on primitives. The d(b, p) kernel (``sim/body_part_distance.py``) and the analytic part
distances (``objects/distance.py``) are exact for boxes; the inflated-geometry far pass
grows a box exactly by delta on every face (``PrimitiveGeom.inflated``; a convex mesh has no
exact offset in MuJoCo); and box-capsule / box-box are mujoco-warp's cheap analytic
collision pairs, while convex meshes go through its general GJK/EPA path with a larger
contact buffer. One box per connected piece (a chair's seat, each leg) keeps the shape
within a piece's oriented bounding box; pieces beyond ``max_boxes`` per part are merged into
one box around them, so a finely tessellated scan does not become hundreds of geoms.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from contactmimic.errors import ClipFormatError
from contactmimic.objects.parts import ObjectCfg, PrimitiveGeom, as_quat, as_vec3

MIN_HALF_SIZE = 0.005
"""Smallest box half-size (m): a flat piece (a board modelled as one quad) still gets a
5 mm thick box, so MuJoCo's collision has a volume to push against."""

STATIC_POSITION_M = 0.005
STATIC_ANGLE_RAD = 0.01
"""An object whose pose moves less than this over the sequence is fixed (a mocap body);
one that moves more is free (a free joint)."""


@dataclass(frozen=True)
class FitCfg:
    """How the mesh becomes primitives and physics."""

    density: float = 500.0
    """kg/m^3 of the fitted boxes (500: wood); mass = density x the boxes' volume."""
    max_boxes: int = 8
    """Boxes per part at most (the largest pieces; the rest share one box)."""
    friction: float = 0.8
    fixed: bool | None = None
    """None: fixed when the object does not move in the sequence (``is_static``)."""


def is_static(poses: np.ndarray) -> bool:
    """True when the (T, 7) pose track moves less than ``STATIC_*`` from its first frame."""
    poses = np.asarray(poses, dtype=np.float64)
    moved = np.linalg.norm(poses[:, :3] - poses[:1, :3], axis=-1).max()
    dots = np.clip(np.abs(poses[:, 3:] @ poses[0, 3:]), 0.0, 1.0)
    turned = float((2.0 * np.arccos(dots)).max())
    return bool(moved < STATIC_POSITION_M and turned < STATIC_ANGLE_RAD)


def fit_box(vertices: np.ndarray) -> PrimitiveGeom:
    """The minimum-volume oriented bounding box of ``vertices`` (n, 3) as a box primitive
    (trimesh's ``oriented_bounds``: the convex hull's best face orientation)."""
    import trimesh
    from scipy.spatial import QhullError

    pts = np.asarray(vertices, dtype=np.float64)
    if len(np.unique(np.round(pts, 9), axis=0)) < 4:
        lo, hi = pts.min(0), pts.max(0)
        centre, rot, extents = (lo + hi) / 2, np.eye(3), hi - lo
    else:
        try:
            to_origin, extents = trimesh.bounds.oriented_bounds(pts)
            inv = np.linalg.inv(to_origin)
            centre, rot = inv[:3, 3], inv[:3, :3]
        except (QhullError, ValueError):  # a flat piece has no 3-D hull: take its AABB
            lo, hi = pts.min(0), pts.max(0)
            centre, rot, extents = (lo + hi) / 2, np.eye(3), hi - lo
    if np.linalg.det(rot) < 0:  # keep a proper rotation (a mirror axis flips nothing on a box)
        rot[:, 2] = -rot[:, 2]
    quat = np.zeros(4)
    import mujoco

    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot).ravel())
    half = np.maximum(np.asarray(extents, dtype=np.float64) / 2.0, MIN_HALF_SIZE)
    return PrimitiveGeom("box", tuple(half), pos=as_vec3(centre), quat=as_quat(quat))


def part_boxes(mesh: object, faces: np.ndarray, max_boxes: int) -> tuple[PrimitiveGeom, ...]:
    """Boxes of the connected pieces of ``mesh`` restricted to ``faces``, largest first."""
    import trimesh

    assert isinstance(mesh, trimesh.Trimesh)
    sub = mesh.submesh([np.asarray(faces)], append=True, repair=False)
    sub.merge_vertices()  # exporters split vertices per face (normals, UVs): weld by position
    pieces = sub.split(only_watertight=False) or [sub]
    pieces = sorted(pieces, key=lambda p: -float(np.prod(np.ptp(p.vertices, axis=0) + 1e-9)))
    boxes = [fit_box(p.vertices) for p in pieces[:max_boxes]]
    rest = pieces[max_boxes:]
    if rest:
        boxes.append(fit_box(np.concatenate([p.vertices for p in rest])))
    return tuple(boxes)


def object_from_mesh(
    mesh: object,
    faces_by_part: Mapping[str, np.ndarray],
    poses: np.ndarray,
    *,
    name: str,
    scale: float = 1.0,
    cfg: FitCfg | None = None,
    where: str = "the object",
) -> ObjectCfg:
    """The object of an imported sequence.

    ``mesh`` is :func:`~contactmimic.retarget.humoto_objects.object_mesh` (robot axes,
    metres, its pose frame), ``faces_by_part`` from :func:`part_faces`, ``poses`` the (T, 7)
    track in the clip's world (already scaled); ``scale`` is the importer's scale to the
    robot, applied to the geometry so that it matches the scaled poses. The object's pose
    is the first frame's."""
    import trimesh

    cfg = cfg or FitCfg()
    if cfg.density <= 0:
        raise ClipFormatError(f"--density {cfg.density} must be > 0 kg/m^3")
    if cfg.max_boxes < 1:
        raise ClipFormatError(f"--max-boxes {cfg.max_boxes} must be >= 1")
    assert isinstance(mesh, trimesh.Trimesh)
    scaled = trimesh.Trimesh(vertices=np.asarray(mesh.vertices) * scale, faces=mesh.faces,
                             process=False)
    parts: dict[str, tuple[PrimitiveGeom, ...]] = {}
    for part, faces in faces_by_part.items():
        if len(faces) == 0:
            raise ClipFormatError(
                f"{where}: part {part!r} names no faces of the mesh; list a primitive index "
                "or a face range [start, stop) that holds faces (docs/humoto.md, part maps)"
            )
        parts[part] = part_boxes(scaled, faces, cfg.max_boxes)
    fixed = is_static(poses) if cfg.fixed is None else cfg.fixed
    volume = sum(g.volume for geoms in parts.values() for g in geoms)
    pose = np.asarray(poses[0], dtype=np.float64)
    return ObjectCfg(
        name=name.replace("/", "_") or "object",
        kind="humoto",
        parts=parts,
        fixed=fixed,
        mass=float(cfg.density * volume),
        friction=cfg.friction,
        pos=tuple(pose[:3]),
        quat=tuple(pose[3:]),
    )
