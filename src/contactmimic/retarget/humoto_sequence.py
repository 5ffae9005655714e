"""One HUMOTO sequence (.glb) read for import: the human's keypoints and the objects' pose
tracks, both resampled to the output rate, the interacted object with its mesh and parts, and
the other objects put beside it (``tools/import_humoto.py --with-objects``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.retarget import humoto

if TYPE_CHECKING:
    import trimesh

STILL_M = 0.01
"""An object imported beside the target (``--with-objects``) moves less than this."""


@dataclass
class SceneObject:
    """An object of the sequence beside the target: its mesh and its faces per part."""

    name: str
    mesh: trimesh.Trimesh
    faces: dict[str, np.ndarray]


@dataclass
class HumotoSequence:
    """What the clip and keypoint writers need from one sequence."""

    kp: humoto.HumanKeypoints  # at the output rate
    tracks: dict[str, np.ndarray]  # object name -> (T, 7) pose at the output rate
    object_name: str | None  # the interacted object
    parts: tuple[str, ...]  # its part names
    faces: dict[str, np.ndarray]  # its faces per part
    mesh: trimesh.Trimesh | None  # its mesh
    info: dict[str, object]  # the import's settings and findings, for the clip's metadata
    others: list[SceneObject] = field(default_factory=list)


@dataclass(frozen=True)
class SequenceRequest:
    """How to read the sequence (the options of ``tools/import_humoto.py``)."""

    glb: Path
    fps_out: float
    animation: int | str | None = None
    fps_in: float | None = None  # default: the keyframe rate
    unit: str = "cm"
    scale_to_robot: float | None = humoto.G1_LEG_LENGTH_M  # None: keep the human's size
    object_name: str | None = None  # default: the only or nearest animated object
    with_objects: str | None = None  # "A,B" or "all"
    part_map: Path | None = None
    needs_object: bool = True  # a contact clip is written
    body_only: bool = False  # no meshes of the objects beside the target


def choose_object(
    tracks: dict[str, np.ndarray], kp: humoto.HumanKeypoints, wanted: str | None, where: str
) -> str | None:
    """The interacted object: ``wanted``, the only animated object, or the one whose origin is
    on average nearest to a wrist."""
    if wanted is not None:
        if wanted not in tracks:
            raise ContactMimicError(
                f"{where} has no animated object node {wanted!r}; it has {sorted(tracks)} "
                "(pass one of them to --object)"
            )
        return wanted
    if not tracks:
        return None
    if len(tracks) == 1:
        return next(iter(tracks))
    wrists = kp.positions[:, [kp.index("left_wrist"), kp.index("right_wrist")]]
    dist = {
        name: float(np.linalg.norm(wrists - pose[:, None, :3], axis=-1).min(axis=1).mean())
        for name, pose in tracks.items()
    }
    best = min(dist, key=dist.__getitem__)
    print(
        f"note: {len(tracks)} animated objects {sorted(tracks)}; using {best!r} (nearest to "
        "the wrists); pass --object to choose another"
    )
    return best


def import_sequence(req: SequenceRequest) -> HumotoSequence:
    """Read, convert and resample: the pieces the writers need."""
    gltf = humoto.read_glb(req.glb)
    where = f"file {gltf.path.name}"
    anim = humoto.get_animation(gltf, req.animation)
    fps_in = req.fps_in or anim.keyframe_fps() or 30.0
    if abs(fps_in - round(fps_in)) < 0.01:  # float32 key times: 30.0003 -> 30
        fps_in = float(round(fps_in))
    globals_ = humoto.sample_animation(gltf, fps_in, req.animation)
    kp = humoto.mixamo_keypoints(
        globals_,
        fps_in,
        unit=req.unit,
        scale_to_robot=req.scale_to_robot,
        where=where,
    )
    tracks = humoto.object_tracks(
        gltf, fps_in, unit=kp.unit, animation=req.animation, globals_=globals_
    )
    if kp.scale != 1.0:  # scale the scene with the human so the contacts stay in place
        for pose in tracks.values():
            pose[:, :3] = humoto.scale_about(pose[:, :3], kp.scale, kp.scale_centre)
    name = choose_object(tracks, kp, req.object_name, where)
    if name is None and req.needs_object:
        raise ContactMimicError(
            f"{where} has no animated object (a mesh node outside the skin whose node or "
            "parent is animated); a contact clip needs the object: export the sequence with "
            "it, or pass --body-only (bare body, no labels) or --keypoints-only OUT.npz"
        )
    part_names: tuple[str, ...] = ()
    faces: dict[str, np.ndarray] = {}
    mesh: trimesh.Trimesh | None = None
    part_map = humoto.load_part_map(req.part_map) if req.part_map is not None else None
    if name is not None:
        mesh, faces = object_parts(gltf, name, part_map, req.part_map, kp.unit, globals_)
        part_names = tuple(faces)
    extras: list[SceneObject] = []
    scene_tracks = dict(tracks)
    if req.with_objects:  # objects beside the target may have no animation at all
        scene_tracks = humoto.object_tracks(gltf, fps_in, unit=kp.unit, animation=req.animation,
                                            include_static=True, globals_=globals_)
        if kp.scale != 1.0:
            for pose in scene_tracks.values():
                pose[:, :3] = humoto.scale_about(pose[:, :3], kp.scale, kp.scale_centre)
    others = other_objects(scene_tracks, name, req.with_objects, where)
    for other in others:
        if not req.body_only:
            o_mesh, o_faces = object_parts(gltf, other, part_map, req.part_map, kp.unit,
                                            globals_)
            extras.append(SceneObject(other, o_mesh, o_faces))
    kp_out = kp.resampled(req.fps_out)
    tracks_out = {n: humoto.resample_poses(p, fps_in, req.fps_out) for n, p in tracks.items()}
    tracks_out.update({n: humoto.resample_poses(scene_tracks[n], fps_in, req.fps_out)
                       for n in others if n not in tracks_out})
    info = {
        "file": gltf.path.name,
        "animation": anim.name,
        "fps_in": fps_in,
        "unit": kp.unit,
        "axes": "zup = s * (z, x, y)_gltf",
        "scale_to_robot": kp.scale,
        "scale_centre": kp.scale_centre.tolist(),
        "object": name or "",
        "objects": sorted(tracks),
        "keypoint_joints": dict(zip(kp.names, kp.joints, strict=True)),
    }
    return HumotoSequence(kp=kp_out, tracks=tracks_out, object_name=name, parts=part_names,
                          faces=faces, mesh=mesh, info=info, others=extras)


def object_parts(gltf: humoto.Gltf, name: str,
                 part_map: dict[str, dict[str, humoto.PartSpec]] | None,
                 part_map_path: Path | None, unit: str,
                 globals_: dict[str, np.ndarray]) -> tuple[trimesh.Trimesh, dict[str, np.ndarray]]:
    """The mesh of object ``name`` and its faces per part (the part map's entry for it, or
    one part without a map)."""
    parts = None
    if part_map is not None:
        if name not in part_map:
            raise ContactMimicError(
                f"part map {part_map_path} names no faces of object {name!r} (it lists "
                f"{sorted(part_map)}); add \"{name}\": {{part: [primitive or [start, stop)]}}"
                " or leave --part-map out for one part"
            )
        parts = part_map[name]
    mesh = humoto.object_mesh(gltf, name, unit=unit, reference=globals_[name][0])
    return mesh, humoto.part_faces(mesh, parts, f"part map {part_map_path}")


def other_objects(tracks: dict[str, np.ndarray], target: str | None, wanted: str | None,
                  where: str) -> list[str]:
    """The objects imported beside the target (``--with-objects A,B`` or ``all``), in the
    file's order; each must stand still (the clip moves only its target)."""
    if not wanted:
        return []
    names = [n for n in tracks if n != target] if wanted == "all" else [
        n.strip() for n in wanted.split(",") if n.strip()]
    unknown = [n for n in names if n not in tracks]
    if unknown:
        raise ContactMimicError(
            f"{where} has no animated object node {unknown[0]!r} (--with-objects); it has "
            f"{sorted(tracks)}")
    if target in names:
        raise ContactMimicError(
            f"--with-objects names the target object {target!r}; list only the others")
    for n in names:
        moved = float(np.linalg.norm(tracks[n][:, :3] - tracks[n][:1, :3], axis=-1).max())
        if moved > STILL_M:
            raise ContactMimicError(
                f"object {n!r} moves {100 * moved:.1f} cm in the sequence; a clip moves only its "
                "target object (--object), so leave it out of --with-objects or make it the "
                "target")
    return names
