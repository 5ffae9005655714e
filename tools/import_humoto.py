"""Import one HUMOTO sequence (.glb) as a G1 motion clip (format v1) or as a keypoint track.

    python tools/import_humoto.py SEQ.glb --out data/humoto_clips/NAME.npz \
        [--part-map map.json] [--unit cm] [--fps-out 50] [--object NODE]
        [--scale-to-robot LEG_M | --no-scale] [--max-frames N]
    python tools/import_humoto.py SEQ.glb --keypoints-only OUT.npz

Reads the GLB (contactmimic.retarget.humoto), samples the animation at its keyframe rate
(30 fps for HUMOTO), converts the Mixamo joints to keypoints and the animated objects to
poses in the robot world frame (Z-up, metres, x forward), resamples to --fps-out (positions
linearly, quaternions by slerp), retargets the keypoints to the G1
(contactmimic.retarget.ik) and writes the clip with metadata source "HUMOTO:<file>",
variant "original". With --keypoints-only it writes the keypoint track instead and does not
retarget. docs/humoto.md describes the conventions and the keypoints file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.retarget import humoto

KEYPOINTS_FORMAT = "contactmimic-keypoints/1"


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


def import_sequence(args: argparse.Namespace) -> dict[str, Any]:
    """Read, convert and resample; returns the pieces the writers need."""
    gltf = humoto.read_glb(args.glb)
    where = f"file {gltf.path.name}"
    anim = humoto.get_animation(gltf, args.animation)
    fps_in = args.fps_in or anim.keyframe_fps() or 30.0
    if abs(fps_in - round(fps_in)) < 0.01:  # float32 key times: 30.0003 -> 30
        fps_in = float(round(fps_in))
    globals_ = humoto.sample_animation(gltf, fps_in, args.animation)
    kp = humoto.mixamo_keypoints(
        globals_,
        fps_in,
        unit=args.unit,
        scale_to_robot=None if args.no_scale else args.scale_to_robot,
        where=where,
    )
    tracks = humoto.object_tracks(
        gltf, fps_in, unit=kp.unit, animation=args.animation, globals_=globals_
    )
    if kp.scale != 1.0:  # scale the scene with the human so the contacts stay in place
        for pose in tracks.values():
            pose[:, :3] = humoto.scale_about(pose[:, :3], kp.scale, kp.scale_centre)
    name = choose_object(tracks, kp, args.object, where)
    part_names: tuple[str, ...] = ()
    if name is not None:
        parts = None
        if args.part_map is not None:
            parts = humoto.load_part_map(args.part_map).get(name)
        mesh = humoto.object_mesh(gltf, name, unit=kp.unit, reference=globals_[name][0])
        part_names = tuple(humoto.part_faces(mesh, parts, f"part map {args.part_map}"))
    kp_out = kp.resampled(args.fps_out)
    tracks_out = {n: humoto.resample_poses(p, fps_in, args.fps_out) for n, p in tracks.items()}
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
    return {"kp": kp_out, "tracks": tracks_out, "object": name, "parts": part_names, "info": info}


def write_keypoints(path: Path, data: dict[str, Any]) -> Path:
    kp: humoto.HumanKeypoints = data["kp"]
    names = sorted(data["tracks"])
    poses = np.stack([data["tracks"][n] for n in names]) if names else np.zeros((0, 0, 7))
    meta = {"format": KEYPOINTS_FORMAT, "source": f"HUMOTO:{data['info']['file']}", **data["info"]}
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        np.savez_compressed(
            f,
            fps=np.float64(kp.fps),
            names=np.array(kp.names),
            positions=kp.positions.astype(np.float32),
            object_names=np.array(names, dtype=str),
            object_pose=poses.astype(np.float32),
            metadata=np.array(json.dumps(meta, sort_keys=True)),
        )
    return path


def _load_retargeter() -> Any:
    try:
        from contactmimic.retarget import ik
    except ModuleNotFoundError as exc:
        if exc.name != "contactmimic.retarget.ik":
            raise
        raise ContactMimicError(
            "the retargeter contactmimic.retarget.ik is not in this checkout yet; "
            "use --keypoints-only OUT.npz to write the keypoint track without retargeting"
        ) from exc
    return ik


def write_clip(path: Path, data: dict[str, Any], max_frames: int | None = None) -> Any:
    """Retarget the keypoints to the bare G1 (no obstacles) and write the clip."""
    import mujoco

    from contactmimic.motion.clip import load_clip, save_clip
    from contactmimic.robots.g1 import constants as g1

    ik = _load_retargeter()
    kp: humoto.HumanKeypoints = data["kp"]
    cfg = ik.RetargetCfg()
    names = [n for n in kp.names if n in cfg.keypoint_frames]  # e.g. the toes have no frame
    T = kp.positions.shape[0] if max_frames is None else min(max_frames, kp.positions.shape[0])
    track = kp.to_track(names=names, frames=T)
    model = mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))
    result = ik.retarget(track, model, cfg)
    name = data["object"]
    summary = {k: (v if np.isfinite(v) else None) for k, v in result.summary().items()}
    info = {**data["info"], "retarget": summary}  # None: not applicable (e.g. no obstacles)
    meta = {
        "source": f"HUMOTO:{data['info']['file']}",
        "variant": "original",
        "inflation_m": 0.0,
        "description": f"HUMOTO sequence {data['info']['file']} retargeted to the G1"
        + (f", object {name}" if name else ""),
        "humoto": info,
    }
    clip = ik.qpos_to_clip(
        result.model,
        result.qpos,
        result.fps,
        meta,
        object_name=name or "",
        object_part_names=data["parts"] if name else (),
        object_pose=data["tracks"][name][:T] if name else None,
    )
    save_clip(clip, path)
    return load_clip(path, expected_joint_names=g1.JOINT_NAMES)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("glb", type=Path, help="HUMOTO sequence .glb")
    p.add_argument("--out", type=Path, help="clip to write (format v1 .npz)")
    p.add_argument(
        "--keypoints-only",
        type=Path,
        metavar="OUT.npz",
        help="write the keypoint track (and object poses) here; no retargeting",
    )
    p.add_argument("--part-map", type=Path, help="part-map JSON (docs/humoto.md)")
    p.add_argument(
        "--unit",
        choices=humoto.UNITS,
        default="cm",
        help="length unit of the file (HUMOTO: cm, the default)",
    )
    p.add_argument("--fps-out", type=float, default=50.0, help="output frame rate (default 50)")
    p.add_argument(
        "--fps-in",
        type=float,
        default=None,
        help="sampling rate of the animation (default: its keyframe rate, e.g. 30)",
    )
    p.add_argument(
        "--animation",
        default=None,
        type=lambda s: int(s) if s.lstrip("-").isdigit() else s,
        help="animation index or name (default: all animations of distinct nodes merged)",
    )
    p.add_argument("--object", default=None, help="object node (default: the only or nearest)")
    p.add_argument(
        "--scale-to-robot",
        type=float,
        default=humoto.G1_LEG_LENGTH_M,
        metavar="LEG_M",
        help="scale the human (and the object poses) uniformly to this leg length "
        f"in m (default: the G1's {humoto.G1_LEG_LENGTH_M})",
    )
    p.add_argument(
        "--no-scale", action="store_true", help="keep the human's size (no --scale-to-robot)"
    )
    p.add_argument(
        "--max-frames",
        type=int,
        default=None,
        help="retarget only the first N output frames (quick checks)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.out is None and args.keypoints_only is None:
        print("error: pass --out CLIP.npz or --keypoints-only OUT.npz", file=sys.stderr)
        return 2
    if args.max_frames is not None and args.max_frames < 2:
        print(
            f"error: --max-frames {args.max_frames} must be >= 2 (a clip has 2+ frames)",
            file=sys.stderr,
        )
        return 2
    if args.fps_out <= 0:
        print(f"error: --fps-out {args.fps_out} must be > 0", file=sys.stderr)
        return 2
    try:
        data = import_sequence(args)
        kp = data["kp"]
        summary = (
            f"{kp.positions.shape[0]} frames at {kp.fps:g} fps, {len(kp.names)} keypoints, "
            f"object {data['object'] or 'none'}"
        )
        if args.keypoints_only is not None:
            path = write_keypoints(args.keypoints_only, data)
            print(f"wrote {path}: {summary}")
        if args.out is not None:
            clip = write_clip(args.out, data, args.max_frames)
            err = clip.metadata["humoto"]["retarget"]
            mean, worst = (err.get(f"{k}_keypoint_error_m") or np.nan for k in ("mean", "max"))
            print(
                f"wrote {args.out}: G1 clip, {clip.num_frames} frames at {clip.fps:g} fps, "
                f"object {clip.object_name or 'none'} {list(clip.object_part_names)}, keypoint "
                f"error mean {mean:.3f} m, max {worst:.3f} m"
            )
    except ContactMimicError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
