"""An imported sequence with its object -> contact clips: the whole-body IK around the object
(the authored clips' non-penetration limits and 4 mm gap), the contact labels, the far
variants (the same keypoint track re-retargeted around the target parts inflated by each
distance) and the report of the clip table (data/humoto_clips/README.md)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip
from contactmimic.motion.far_variants import far_clip_stem
from contactmimic.motion.targets import default_target_pairs, format_target_pairs
from contactmimic.objects.mjcf import object_editor
from contactmimic.objects.parts import ObjectCfg, qualified_part_names
from contactmimic.objects.serialize import scene_objects_metadata
from contactmimic.retarget.ik import (
    KeypointTrack,
    RetargetCfg,
    RetargetResult,
    qpos_to_clip,
    retarget,
)
from contactmimic.retarget.labels import contact_distances, extract_contact_labels
from contactmimic.retarget.pipeline import CONTACT_GAP
from contactmimic.retarget.support import support_check
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, compile_scene

FAR_INFLATIONS_M: tuple[float, ...] = (0.05, 0.075, 0.10)
"""The paper's 5-10 cm range of the inflated-geometry augmentation."""


def far_clip_name(stem: str, inflation_m: float) -> str:
    """File name of a far variant, as the shipped clips name theirs
    (``motion/far_variants.py``): ``<stem>_far_50mm.npz``, ``_far_75mm``, ``_far_100mm``."""
    return far_clip_stem(stem, inflation_m) + ".npz"


@dataclass
class ImportedClips:
    original: MotionClip
    far: dict[float, MotionClip] = field(default_factory=dict)
    """Inflation (m) -> far clip."""
    report: dict[str, Any] = field(default_factory=dict)


def _solve(track: KeypointTrack, obj: ObjectCfg, poses: np.ndarray | None,
           others: Sequence[ObjectCfg] = ()) -> tuple[mujoco.MjModel, RetargetResult]:
    """Retarget around the target ``obj`` (moving along ``poses`` when free) and the fixed
    ``others``, keeping the robot out of all of them."""
    objects = (obj, *others)
    m = compile_scene(SceneCfg(robot=robot_cfg(), editors=tuple(object_editor(o) for o in objects)))
    res = retarget(
        track,
        m,
        RetargetCfg(collision_min_distance=CONTACT_GAP),
        objects=objects,
        object_poses={obj.name: poses} if poses is not None else None,
    )
    return m, res


def _labels(m: mujoco.MjModel, qpos: np.ndarray, obj: ObjectCfg, poses: np.ndarray | None,
            others: Sequence[ObjectCfg]) -> np.ndarray:
    """(T, B, P) labels against the target and the others, columns in scene order."""
    return np.concatenate(
        [extract_contact_labels(m, qpos, obj, object_pose=poses)]
        + [extract_contact_labels(m, qpos, o) for o in others], axis=-1)


def _penetration(res: RetargetResult) -> float:
    return float(max(0.0, -float(np.min(res.min_obstacle_distance))))


def _default_target(labels: np.ndarray, obj: ObjectCfg) -> tuple[list[str], list[str]]:
    """Every pair with ``obj`` labelled in >= 5% of the frames; an error when there is none."""
    own = obj.part_names
    target = default_target_pairs(labels[..., : len(own)], g1.CONTACT_BODIES, own)
    if not target[0]:
        raise ContactMimicError(
            f"no robot body comes within 1 cm of object {obj.name!r} in >= 5% of the "
            "retargeted frames, so there is no contact to condition on; name the contact "
            "with --target body:part (e.g. right_wrist_yaw:" + own[0] + ") or check "
            "--object and the part map"
        )
    return target


def _far_clips(
    track: KeypointTrack,
    obj: ObjectCfg,
    poses: np.ndarray | None,
    others: Sequence[ObjectCfg],
    solved: tuple[mujoco.MjModel, RetargetResult],
    meta: dict[str, Any],
    clip_args: dict[str, Any],
    tparts: list[str],
    target_idx: tuple[list[int], list[int]],
    task: np.ndarray,
    inflations: Sequence[float],
    far_names: dict[str, str],
) -> tuple[dict[float, MotionClip], dict[str, dict[str, float]]]:
    """One far clip per inflation of the target parts ``tparts`` (its target labels cleared)
    and its report entry, from the original's solution ``solved`` and task labels ``task``."""
    m, res = solved
    body_idx, part_idx = target_idx
    fars: dict[float, MotionClip] = {}
    far_reports: dict[str, dict[str, float]] = {}
    d0 = contact_distances(m, res.qpos, obj, object_pose=poses, distmax=1.0)
    for delta in inflations:
        _, res_far = _solve(track, obj.inflated(tparts, delta), poses, others)
        lab = _labels(m, res_far.qpos, obj, poses, others)
        lab[np.ix_(range(lab.shape[0]), body_idx, part_idx)] = 0
        d1 = contact_distances(m, res_far.qpos, obj, object_pose=poses, distmax=1.0)
        clear = d1[:, body_idx][:, :, part_idx]
        fars[delta] = qpos_to_clip(
            m,
            res_far.qpos,
            track.fps,
            {**meta, "variant": "inflated", "inflation_m": float(delta)},
            contact_labels=lab,
            **clip_args,
        )
        mask = task.astype(bool)
        gain = (clear - d0[:, body_idx][:, :, part_idx])[mask]
        far_reports[far_names[f"{delta:g}"]] = {
            "inflation_m": float(delta),
            "min_clearance_to_target_m": float(clear.min()),
            "clearance_gain_mean_m": float(gain.mean()) if gain.size else float("nan"),
            "max_penetration_m": _penetration(res_far),
        }
    return fars, far_reports


def build_clips(
    track: KeypointTrack,
    obj: ObjectCfg,
    poses: np.ndarray | None,
    metadata: Mapping[str, Any],
    *,
    stem: str,
    target: tuple[list[str], list[str]] | None = None,
    inflations: Sequence[float] = FAR_INFLATIONS_M,
    others: Sequence[ObjectCfg] = (),
) -> ImportedClips:
    """Retarget ``track`` around ``obj`` (``poses`` (T, 7) for a free object, None for a fixed
    one) and the fixed ``others`` (the rest of the scene), label it against all of them, and
    make one far clip per inflation. ``target`` (bodies, parts of ``obj``) defaults to every
    pair with ``obj`` labelled in >= 5% of the frames; the far clips inflate its parts. With
    others the label columns are ``entity/part`` (``objects.parts.qualified_part_names``)."""
    if any(not o.fixed for o in others):
        raise ContactMimicError(
            "the other objects of a clip stand still (the clip stores one object track); "
            "import them as fixed")
    own = obj.part_names
    scene = (obj, *others)
    parts = qualified_part_names(scene)
    m, res = _solve(track, obj, poses, others)
    labels = _labels(m, res.qpos, obj, poses, others)
    bodies, tparts = target if target is not None else _default_target(labels, obj)
    body_idx = [g1.CONTACT_BODIES.index(b) for b in bodies]
    part_idx = [own.index(p) for p in tparts]  # the target's columns come first
    columns = [parts[i] for i in part_idx]
    far_names = {f"{d:g}": far_clip_name(stem, d) for d in inflations}
    summary = {k: (v if np.isfinite(v) else None) for k, v in res.summary().items()}
    meta = {
        **dict(metadata),
        "humoto": {**dict(metadata.get("humoto", {})), "retarget": summary},
        "name": stem,
        "variant": "original",
        "inflation_m": 0.0,
        **scene_objects_metadata(scene, obj),
        "target_parts": columns,
        "target_bodies": list(bodies),
        "mode": "balanced",
        "far_variants": far_names,
    }
    clip_args: dict[str, Any] = {"object_name": obj.name, "object_part_names": parts,
                                 "object_pose": poses}
    original = qpos_to_clip(m, res.qpos, track.fps, meta, contact_labels=labels, **clip_args)
    task = labels[:, body_idx][:, :, part_idx]
    report: dict[str, Any] = {
        "name": stem,
        "object": obj.name,
        **({"objects": [o.name for o in scene]} if others else {}),
        "fixed": obj.fixed,
        "mass_kg": obj.mass,
        "frames": int(track.num_frames),
        "duration_s": (track.num_frames - 1) / track.fps,
        "target": format_target_pairs(bodies, tparts),
        "target_parts": list(tparts),
        "target_bodies": list(bodies),
        "ref_target_bodies": float(task.any(-1).sum(-1).mean()),
        "ref_per_pair": {
            f"{b.removesuffix('_link')}:{p}": float(labels[:, bi, pj].mean())
            for b, bi in zip(bodies, body_idx, strict=True)
            for p, pj in zip(tparts, part_idx, strict=True)
        },
        "max_penetration_m": _penetration(res),
        "max_keypoint_error_m": float(np.nanmax(res.max_keypoint_error)),
        **support_check(m, res.qpos, labels),
        "far": {},
    }
    fars, report["far"] = _far_clips(track, obj, poses, others, (m, res), meta, clip_args,
                                     list(tparts), (body_idx, part_idx), task, inflations,
                                     far_names)
    return ImportedClips(original, fars, report)


TABLE_HEADER = (
    "| motion | file (+ far) | duration s | frames | object | target contact | Ref (mean "
    "target bodies in contact) | inflation m | far min clearance m | max penetration m | "
    "CoM supported |\n" + "|---" * 11 + "|"
)


def report_markdown(report: Mapping[str, Any], clip_file: str) -> str:
    """The clip's row of the clip table (data/humoto_clips/README.md), then Ref per target
    pair and the far variants."""
    far = report["far"]
    files = f"`{clip_file}`" + "".join(f" + `{n}`" for n in far)
    pair = (
        f"{', '.join(b.removesuffix('_link') for b in report['target_bodies'])} / "
        f"{', '.join(report['target_parts'])}"
    )
    infl = ", ".join(f"{v['inflation_m']:.3f}" for v in far.values()) or "-"
    clear = ", ".join(f"{v['min_clearance_to_target_m']:.3f}" for v in far.values()) or "-"
    pen = max([report["max_penetration_m"], *(v["max_penetration_m"] for v in far.values())])
    row = (
        f"| {report['name']} | {files} | {report['duration_s']:.1f} | {report['frames']} | "
        f"{report['object']} ({'fixed' if report['fixed'] else 'free'}) | {pair} | "
        f"{report['ref_target_bodies']:.2f} | {infl} | {clear} | {pen:.3f} | "
        f"{100 * report['supported_fraction']:.0f}% |"
    )
    pairs = "\n".join(f"| {k} | {v:.2f} |" for k, v in report["ref_per_pair"].items())
    return (
        f"# {report['name']}\n\n{TABLE_HEADER}\n{row}\n\n"
        f"Ref per target pair (fraction of frames labelled):\n\n| pair | Ref |\n|---|---|\n"
        f"{pairs}\n\nCoM outside the support at most {report['max_com_outside_m']:.3f} m; "
        f"keypoint error at most {report['max_keypoint_error_m']:.3f} m; object mass "
        f"{report['mass_kg']:.2f} kg.\n" + _reference_score_markdown(report)
    )


def _reference_score_markdown(report: Mapping[str, Any]) -> str:
    """The clip's reference on its own contact rewards (tools/import_humoto.py adds it)."""
    s = report.get("reference_score")
    if s is None:
        return ""
    flip = (f"{s['flipped_label_match']:.3f} with its task labels flipped (on "
            f"{s['on_label_match']:.3f} over the same {s['flipped_frames']} frames)"
            if s["flipped_frames"] else "no task contact to flip")
    verdict = ("passes" if s["passes"] else "FAILS: fix the clip or its labels before "
               "training (docs/humoto.md)")
    return (f"\nThe reference on its own contact rewards (held on the near reference, "
            f"{s['frames']} frames): label match {s['label_match']:.3f} (>= 0.9), r_cd- "
            f"{s['distance_penalty']:.3f} (= 0), label match {flip}: {verdict}.\n")


def write_report(report: Mapping[str, Any], clip_path: Path) -> Path:
    import json

    out = clip_path.with_name(f"{clip_path.stem}_report.md")
    out.write_text(report_markdown(report, clip_path.name))
    out.with_suffix(".json").write_text(json.dumps(report, indent=2, default=float))
    return out
