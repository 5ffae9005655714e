"""Import one HUMOTO sequence (.glb) with its object as a G1 contact clip (format v1), its far
variants, the label timeline and a report; or as a keypoint track.

    python tools/import_humoto.py SEQ.glb --part-map map.json --out data/my/NAME.npz \
        [--target body:part,...] [--density KG_M3] [--fixed | --free] [--far-cm 5,7.5,10]
        [--unit cm] [--fps-out 50] [--object NODE] [--with-objects NODE,...|all]
        [--scale-to-robot LEG_M | --no-scale]
        [--max-frames N] [--body-only]
    python tools/import_humoto.py SEQ.glb --keypoints-only OUT.npz

Reads the GLB (contactmimic.retarget.humoto), samples the animation at its keyframe rate
(30 fps for HUMOTO), converts the Mixamo joints to keypoints and the animated objects to
poses in the robot world frame (Z-up, metres, x forward), resamples to --fps-out (positions
linearly, quaternions by slerp), fits the object's parts with boxes
(contactmimic.retarget.humoto_fit), retargets the keypoints to the G1 around the object
(contactmimic.retarget.humoto_clip: the IK's non-penetration limits), labels the contacts,
re-retargets around the inflated target parts for each far variant and writes NAME.npz,
NAME_far_50mm.npz, NAME_far_75mm.npz, NAME_far_100mm.npz (5, 7.5, 10 cm), NAME_timeline.png and
NAME_report.md/.json. The clip trains with `cm-train --task Contact-Clip --clip NAME.npz`.
--body-only retargets the bare body (no object, no labels); --keypoints-only writes the
keypoint track and does not retarget. --with-objects puts other objects of the sequence into
the clip's scene beside the target, fixed where they stand, each fitted from its own part-map
entry: retargeting keeps the robot out of all of them and the labels cover their parts
(``entity/part``). docs/humoto.md describes the conventions.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from contactmimic.cli.args import Parser, count, positive_float, summary
from contactmimic.errors import ContactMimicError
from contactmimic.retarget import humoto

REPO = Path(__file__).resolve().parents[1]

KEYPOINTS_FORMAT = "contactmimic-keypoints/1"
STILL_M = 0.01
"""An object imported beside the target (``--with-objects``) moves less than this."""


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
    needs_object = args.out is not None and not args.body_only
    if name is None and needs_object:
        raise ContactMimicError(
            f"{where} has no animated object (a mesh node outside the skin whose node or "
            "parent is animated); a contact clip needs the object: export the sequence with "
            "it, or pass --body-only (bare body, no labels) or --keypoints-only OUT.npz"
        )
    part_names: tuple[str, ...] = ()
    faces: dict[str, np.ndarray] = {}
    mesh = None
    part_map = humoto.load_part_map(args.part_map) if args.part_map is not None else None
    if name is not None:
        mesh, faces = object_parts(gltf, name, part_map, args, kp.unit, globals_)
        part_names = tuple(faces)
    extras = []
    scene_tracks = dict(tracks)
    if args.with_objects:  # objects beside the target may have no animation at all
        scene_tracks = humoto.object_tracks(gltf, fps_in, unit=kp.unit, animation=args.animation,
                                            include_static=True, globals_=globals_)
        if kp.scale != 1.0:
            for pose in scene_tracks.values():
                pose[:, :3] = humoto.scale_about(pose[:, :3], kp.scale, kp.scale_centre)
    others = other_objects(scene_tracks, name, args.with_objects, where)
    for other in others:
        if not args.body_only:
            o_mesh, o_faces = object_parts(gltf, other, part_map, args, kp.unit, globals_)
            extras.append({"name": other, "mesh": o_mesh, "faces": o_faces})
    kp_out = kp.resampled(args.fps_out)
    tracks_out = {n: humoto.resample_poses(p, fps_in, args.fps_out) for n, p in tracks.items()}
    tracks_out.update({n: humoto.resample_poses(scene_tracks[n], fps_in, args.fps_out)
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
    return {"kp": kp_out, "tracks": tracks_out, "object": name, "parts": part_names,
            "faces": faces, "mesh": mesh, "info": info, "others": extras}


def object_parts(gltf: Any, name: str, part_map: dict[str, Any] | None,
                 args: argparse.Namespace, unit: str,
                 globals_: dict[str, np.ndarray]) -> tuple[Any, dict[str, np.ndarray]]:
    """The mesh of object ``name`` and its faces per part (the part map's entry for it, or
    one part without a map)."""
    parts = None
    if part_map is not None:
        if name not in part_map:
            raise ContactMimicError(
                f"part map {args.part_map} names no faces of object {name!r} (it lists "
                f"{sorted(part_map)}); add \"{name}\": {{part: [primitive or [start, stop)]}}"
                " or leave --part-map out for one part"
            )
        parts = part_map[name]
    mesh = humoto.object_mesh(gltf, name, unit=unit, reference=globals_[name][0])
    return mesh, humoto.part_faces(mesh, parts, f"part map {args.part_map}")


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
    track = _track(data, max_frames)
    model = mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))
    result = ik.retarget(track, model, ik.RetargetCfg())
    name = data["object"]
    clip = ik.qpos_to_clip(
        result.model,
        result.qpos,
        result.fps,
        _metadata(data, result, "retargeted to the bare G1 (no object limits, no labels)"),
        object_name=name or "",
        object_part_names=data["parts"] if name else (),
        object_pose=data["tracks"][name][: track.num_frames] if name else None,
    )
    save_clip(clip, path)
    return load_clip(path, expected_joint_names=g1.JOINT_NAMES)


def _track(data: dict[str, Any], max_frames: int | None) -> Any:
    ik = _load_retargeter()
    kp: humoto.HumanKeypoints = data["kp"]
    names = [n for n in kp.names if n in ik.RetargetCfg().keypoint_frames]  # no toe frames
    T = kp.positions.shape[0] if max_frames is None else min(max_frames, kp.positions.shape[0])
    return kp.to_track(names=names, frames=T)


def _metadata(data: dict[str, Any], result: Any, how: str) -> dict[str, Any]:
    summary = {k: (v if np.isfinite(v) else None) for k, v in result.summary().items()}
    name = data["object"]
    return {
        "source": f"HUMOTO:{data['info']['file']}",
        "variant": "original",
        "inflation_m": 0.0,
        "description": f"HUMOTO sequence {data['info']['file']} {how}"
        + (f", object {name}" if name else ""),
        "humoto": {**data["info"], "retarget": summary},  # None: not applicable
    }


def write_contact_clips(path: Path, data: dict[str, Any], args: argparse.Namespace) -> Any:
    """Fit the object, retarget around it, label, make the far variants; write the clips,
    the label timeline and the report. Returns the loaded original clip."""
    from contactmimic.motion.clip import load_clip, save_clip
    from contactmimic.motion.targets import parse_target_pairs
    from contactmimic.retarget import humoto_clip
    from contactmimic.retarget.humoto_fit import FitCfg, object_from_mesh
    from contactmimic.robots.g1 import constants as g1
    from contactmimic.utils.progress import progress_bar

    bar = progress_bar(5, f"import {path.stem}", unit="stage", quiet=args.quiet)
    bar.set_postfix_str("fitting the object")
    track = _track(data, args.max_frames)
    T = track.num_frames
    name = data["object"]
    poses = data["tracks"][name][:T]
    fit = FitCfg(density=args.density, max_boxes=args.max_boxes, fixed=args.fixed)
    obj = object_from_mesh(
        data["mesh"],
        data["faces"],
        poses,
        name=name,
        scale=data["info"]["scale_to_robot"],
        cfg=fit,
        where=f"object {name!r} of {data['info']['file']}",
    )
    others = []
    for extra in data.get("others", []):
        still = data["tracks"][extra["name"]][:T]
        others.append(object_from_mesh(
            extra["mesh"], extra["faces"], still, name=extra["name"],
            scale=data["info"]["scale_to_robot"],
            cfg=FitCfg(density=args.density, max_boxes=args.max_boxes, fixed=True),
            where=f"object {extra['name']!r} of {data['info']['file']}"))
    target = None
    if args.target is not None:
        target = parse_target_pairs(args.target, g1.CONTACT_BODIES, obj.part_names)
    info = {**data["info"], "object_fit": {"primitives": "oriented boxes, one per connected "
            "piece of each part", "density_kg_m3": fit.density, "max_boxes": fit.max_boxes}}
    meta = {
        "source": f"HUMOTO:{data['info']['file']}",
        "description": f"HUMOTO sequence {data['info']['file']} retargeted to the G1 around "
        f"object {obj.name}",
        "humoto": info,
    }
    bar.update(1)
    bar.set_postfix_str("retargeting, labels, far variants")
    clips = humoto_clip.build_clips(
        track,
        obj,
        None if obj.fixed else poses,
        meta,
        stem=path.stem,
        target=target,
        inflations=args.far_cm,
        others=others,
    )
    bar.update(1)
    bar.set_postfix_str("writing the clips")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_clip(clips.original, path)
    for delta, far in clips.far.items():
        save_clip(far, path.with_name(humoto_clip.far_clip_name(path.stem, delta)))
    from contactmimic.viewer.clip_media import plot_timeline

    bar.update(1)
    bar.set_postfix_str("label timeline")
    plot_timeline(clips.original, path.with_name(f"{path.stem}_timeline.png"))
    bar.update(1)
    bar.set_postfix_str("reference on its own rewards")
    clips.report["reference_score"] = reference_score(path)
    bar.update(1)
    bar.close()
    report = humoto_clip.write_report(clips.report, path)
    print(humoto_clip.report_markdown(clips.report, path.name))
    print(f"wrote {report} and {report.with_suffix('.json').name}")
    return load_clip(path, expected_joint_names=g1.JOINT_NAMES)


def reference_score(path: Path) -> dict[str, Any]:
    """How the written clip's reference scores on its own contact rewards, trained as
    ``Contact-Clip`` (``eval/reference_score.py``): held on the near reference it should get
    r_cd- = 0 and a label match >= 0.9, and be penalised with its task labels flipped."""
    from dataclasses import asdict

    from contactmimic.eval.reference_score import reference_env, score_reference

    score = score_reference(reference_env("Contact-Clip", 8, clip=str(path)), "Contact-Clip")
    return {**asdict(score), "passes": score.passes}


def build_parser() -> argparse.ArgumentParser:
    p = Parser(description=summary(__doc__))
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
    p.add_argument("--fps-out", type=positive_float, default=50.0,
                   help="output frame rate (default 50)")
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
    p.add_argument("--with-objects", default=None, metavar="NODE,...|all",
                   help="other objects of the sequence to put in the clip's scene, fixed where "
                   "they stand (each with its part-map entry); the labels then cover their "
                   "parts too, as entity/part")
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
    p.add_argument("--target", default=None, metavar="BODY:PART,...",
                   help="target contact pairs (default: every pair labelled in >= 5%% of the "
                   "frames), e.g. right_wrist_yaw:top; the far variants inflate these parts")
    p.add_argument("--density", type=positive_float, default=500.0,
                   help="density of the object's fitted boxes in kg/m^3 (default 500: wood)")
    p.add_argument("--max-boxes", type=count(), default=8,
                   help="boxes per part at most (default 8; one per connected piece)")
    fixed = p.add_mutually_exclusive_group()
    fixed.add_argument("--fixed", dest="fixed", action="store_const", const=True, default=None,
                       help="the object is fixed (a mocap body); default: fixed when it does "
                       "not move in the sequence")
    fixed.add_argument("--free", dest="fixed", action="store_const", const=False,
                       help="the object is free (a free joint, mass from --density)")
    p.add_argument("--far-cm", type=_cm_list, default=(0.05, 0.075, 0.10), metavar="CM,...",
                   help="inflations of the far variants in cm (default 5,7.5,10); '' for none")
    p.add_argument("--body-only", action="store_true",
                   help="retarget the bare body: no object limits, labels or far variants")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--max-frames",
        type=count(),
        default=None,
        help="retarget only the first N output frames (quick checks)",
    )
    return p


def _cm_list(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) / 100.0 for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a list of cm like 5,7.5,10") from None
    if any(v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: inflations must be > 0 cm")
    return values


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
            if args.body_only:
                clip = write_clip(args.out, data, args.max_frames)
            else:
                clip = write_contact_clips(args.out, data, args)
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
