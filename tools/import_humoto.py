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
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from contactmimic.cli.args import Parser, count, positive_float, summary
from contactmimic.errors import ContactMimicError
from contactmimic.retarget import humoto
from contactmimic.retarget.humoto_sequence import HumotoSequence, SequenceRequest, import_sequence

if TYPE_CHECKING:
    from contactmimic.motion.clip import MotionClip
    from contactmimic.retarget.ik_config import KeypointTrack, RetargetResult

REPO = Path(__file__).resolve().parents[1]

KEYPOINTS_FORMAT = "contactmimic-keypoints/1"

def write_keypoints(path: Path, data: HumotoSequence) -> Path:
    kp: humoto.HumanKeypoints = data.kp
    names = sorted(data.tracks)
    poses = np.stack([data.tracks[n] for n in names]) if names else np.zeros((0, 0, 7))
    meta = {"format": KEYPOINTS_FORMAT, "source": f"HUMOTO:{data.info['file']}", **data.info}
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


def _load_retargeter() -> ModuleType:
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


def write_clip(path: Path, data: HumotoSequence, max_frames: int | None = None) -> MotionClip:
    """Retarget the keypoints to the bare G1 (no obstacles) and write the clip."""
    import mujoco

    from contactmimic.motion.clip import load_clip, save_clip
    from contactmimic.robots.g1 import constants as g1

    ik = _load_retargeter()
    track = _track(data, max_frames)
    model = mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))
    result = ik.retarget(track, model, ik.RetargetCfg())
    name = data.object_name
    clip = ik.qpos_to_clip(
        result.model,
        result.qpos,
        result.fps,
        _metadata(data, result, "retargeted to the bare G1 (no object limits, no labels)"),
        object_name=name or "",
        object_part_names=data.parts if name else (),
        object_pose=data.tracks[name][: track.num_frames] if name else None,
    )
    save_clip(clip, path)
    return load_clip(path, expected_joint_names=g1.JOINT_NAMES)


def _track(data: HumotoSequence, max_frames: int | None) -> KeypointTrack:
    ik = _load_retargeter()
    kp: humoto.HumanKeypoints = data.kp
    names = [n for n in kp.names if n in ik.RetargetCfg().keypoint_frames]  # no toe frames
    T = kp.positions.shape[0] if max_frames is None else min(max_frames, kp.positions.shape[0])
    return kp.to_track(names=names, frames=T)


def _metadata(data: HumotoSequence, result: RetargetResult, how: str) -> dict[str, Any]:
    summary = {k: (v if np.isfinite(v) else None) for k, v in result.summary().items()}
    name = data.object_name
    return {
        "source": f"HUMOTO:{data.info['file']}",
        "variant": "original",
        "inflation_m": 0.0,
        "description": f"HUMOTO sequence {data.info['file']} {how}"
        + (f", object {name}" if name else ""),
        "humoto": {**data.info, "retarget": summary},  # None: not applicable
    }


def write_contact_clips(path: Path, data: HumotoSequence, args: argparse.Namespace) -> MotionClip:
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
    name = data.object_name
    poses = data.tracks[name][:T]
    fit = FitCfg(density=args.density, max_boxes=args.max_boxes, fixed=args.fixed)
    obj = object_from_mesh(
        data.mesh,
        data.faces,
        poses,
        name=name,
        scale=data.kp.scale,
        cfg=fit,
        where=f"object {name!r} of {data.info['file']}",
    )
    others = []
    for extra in data.others:
        still = data.tracks[extra.name][:T]
        others.append(object_from_mesh(
            extra.mesh, extra.faces, still, name=extra.name,
            scale=data.kp.scale,
            cfg=FitCfg(density=args.density, max_boxes=args.max_boxes, fixed=True),
            where=f"object {extra.name!r} of {data.info['file']}"))
    target = None
    if args.target is not None:
        target = parse_target_pairs(args.target, g1.CONTACT_BODIES, obj.part_names)
    info = {**data.info, "object_fit": {"primitives": "oriented boxes, one per connected "
            "piece of each part", "density_kg_m3": fit.density, "max_boxes": fit.max_boxes}}
    meta = {
        "source": f"HUMOTO:{data.info['file']}",
        "description": f"HUMOTO sequence {data.info['file']} retargeted to the G1 around "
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


def sequence_request(args: argparse.Namespace) -> SequenceRequest:
    return SequenceRequest(
        glb=args.glb, fps_out=args.fps_out, animation=args.animation, fps_in=args.fps_in,
        unit=args.unit, scale_to_robot=None if args.no_scale else args.scale_to_robot,
        object_name=args.object, with_objects=args.with_objects, part_map=args.part_map,
        needs_object=args.out is not None and not args.body_only, body_only=args.body_only)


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
        data = import_sequence(sequence_request(args))
        kp = data.kp
        summary = (
            f"{kp.positions.shape[0]} frames at {kp.fps:g} fps, {len(kp.names)} keypoints, "
            f"object {data.object_name or 'none'}"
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
