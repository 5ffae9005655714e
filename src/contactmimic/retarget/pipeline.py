"""Authored motion -> retargeted clips: the original, and the far (inflated-geometry)
variant, with contact labels, diagnostics and the numbers of the clip table."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip
from contactmimic.objects.mjcf import object_editor, pressed_twin_editor
from contactmimic.objects.parts import ObjectCfg, qualified_part_names
from contactmimic.objects.serialize import scene_objects_metadata
from contactmimic.retarget.authoring import MotionScript, SketchModel, min_jerk, script_track
from contactmimic.retarget.far_report import far_key, far_report, shift_report
from contactmimic.retarget.ik import (
    KeypointTrack,
    RetargetCfg,
    RetargetResult,
    qpos_to_clip,
    retarget,
)
from contactmimic.retarget.labels import extract_contact_labels, reference_contact_report
from contactmimic.retarget.support import support_check
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, SpecEditor, compile_scene

CONTACT_GAP = 0.001
"""Distance the retargeter keeps between robot and object geoms: a contact rests 1 mm from
the surface, inside the 1 cm label threshold, with no penetration, so a robot held on the
reference settles onto it within a few tens of milliseconds (``eval/reference_score.py``);
at 4 mm the seated thighs stayed off the seat."""

PRESS_DEPTH = 0.003
"""How much closer than ``CONTACT_GAP`` the task pairs (target bodies x target parts) may
come: 2 mm into the part. A servo-held robot only feels a contact its reference presses
into (a hand resting 1 mm off a vertical board or a free box feels nothing), while every
other pair keeps the gap (a global -2 mm let unlabelled bodies sink up to 17 mm)."""

SOURCE = "authored: tools/make_clips.py (keyframed sketch + IK retargeting; not HUMOTO data)"


@dataclass
class AuthoredClips:
    original: MotionClip
    far: dict[float, MotionClip] = field(default_factory=dict)
    """Inflation (m) -> far clip, in the order of the script's ``inflations_m``."""
    report: dict[str, Any] = field(default_factory=dict)


def _scene(objects: Sequence[ObjectCfg]) -> mujoco.MjModel:
    return compile_scene(SceneCfg(robot=robot_cfg(),
                                  editors=tuple(object_editor(o) for o in objects)))


def _column(script: MotionScript, part: str) -> str:
    """The label column of a part of the target object: ``entity/part`` in a scene of
    several objects (``objects.parts.qualified_part_names``)."""
    return part if len(script.objects) == 1 else f"{script.target_object}/{part}"


def _labels(m: mujoco.MjModel, qpos: np.ndarray, script: MotionScript,
            poses: np.ndarray | None) -> np.ndarray:
    """(T, B, P) labels against every object of the scene, columns in scene order;
    ``poses`` is the target object's track (the others stand still)."""
    return np.concatenate([
        extract_contact_labels(m, qpos, o, object_pose=poses if o.name == script.target_object
                               else None)
        for o in script.objects], axis=-1)


def object_poses(script: MotionScript, num_frames: int) -> np.ndarray | None:
    """(T, 7) pose of a free target object (None for fixed ones): it rides with the hands
    along ``script.object_heights`` (the boxes of Pick-Up-Box and Pick-Box-From-Table);
    else it stays where it is placed."""
    obj = script.object()
    if obj.fixed:
        return None
    poses = np.tile(np.array([*obj.pos, *obj.quat]), (num_frames, 1))
    if script.object_heights:
        times = np.arange(num_frames) / script.fps
        poses[:, 2] = _min_jerk_track(list(script.object_heights), times)
    return poses


def _min_jerk_track(keys: list[tuple[float, float]], times: np.ndarray) -> np.ndarray:
    """(T,) values of (time, value) keyframes at ``times``, min-jerk between keyframes."""
    out = np.empty(times.shape[0])
    starts = [k[0] for k in keys]
    for i, t in enumerate(times):
        j = max(0, min(int(np.searchsorted(starts, t, side="right")) - 1, len(keys) - 2))
        (t0, z0), (t1, z1) = keys[j], keys[j + 1]
        out[i] = z0 + float(min_jerk(np.array((t - t0) / (t1 - t0)))) * (z1 - z0)
    return out


def _solve(
    script: MotionScript,
    obj: ObjectCfg,
    track: KeypointTrack,
    poses: np.ndarray | None,
    sketch_q0: np.ndarray,
    press: bool = True,
) -> tuple[mujoco.MjModel, RetargetResult]:
    """Retarget ``track`` around the scene's objects with ``obj`` as the target (the
    script's, or its inflated twin), starting from the sketch's first configuration;
    ``press``: the task pairs rest ``PRESS_DEPTH`` closer (not for far variants, which keep
    away from the inflated geometry). Returns the scene without the press twins (what the
    labels and the clip are computed in) and the result, whose ``min_obstacle_distance``
    is measured to the real surfaces."""
    objects = tuple(obj if o.name == obj.name else o for o in script.objects)
    m = _scene(objects)
    editors: tuple[SpecEditor, ...] = tuple(object_editor(o) for o in objects)
    if press:
        editors += (pressed_twin_editor(obj, script.target_parts, PRESS_DEPTH),)
    solve_model = compile_scene(SceneCfg(robot=robot_cfg(), editors=editors))
    init = sketch_q0 if poses is None else np.concatenate((sketch_q0, poses[0]))
    plant = planted_feet(track)
    res = retarget(
        track,
        solve_model,
        contact_retarget_cfg(obj, script.target_bodies, script.target_parts, press),
        objects=objects,
        object_poses={obj.name: poses} if poses is not None else None,
        init_qpos=init if init.shape[0] == m.nq else None,
        plant=plant,
    )
    if press:
        res.min_obstacle_distance = surface_distances(m, res.qpos, objects)
    return m, res


def surface_distances(m: mujoco.MjModel, qpos: np.ndarray,
                      obj: ObjectCfg | Sequence[ObjectCfg]) -> np.ndarray:
    """(T,) the smallest signed distance between the robot's collision geoms and the
    geoms of the object (or objects) per frame (negative: penetration), up to 0.1 m."""
    from contactmimic.motion.fk import robot_body_ids
    from contactmimic.retarget.ik_scene import collision_geoms, object_geom_ids
    from contactmimic.retarget.ik_terms import ObstacleLimit

    objects = (obj,) if isinstance(obj, ObjectCfg) else tuple(obj)
    robot = collision_geoms(m, robot_body_ids(m, g1.ROOT_BODY).tolist())
    pairs = [(a, b) for a in robot for o in objects for b in object_geom_ids(m, o)]
    limit = ObstacleLimit(m, pairs)
    d = mujoco.MjData(m)
    out = np.empty(qpos.shape[0])
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        out[t] = limit.min_distance_of(d, 0.1)
    return out


def contact_retarget_cfg(obj: ObjectCfg, target_bodies: Sequence[str],
                         target_parts: Sequence[str], press: bool = True) -> RetargetCfg:
    """The retargeting settings of a contact clip: ``CONTACT_GAP`` from every object geom,
    the task pairs (their part's twins, ``pressed_twin_editor``) ``PRESS_DEPTH`` closer
    when ``press``."""
    pairs = tuple((tuple(g1.CONTACT_GEOMS[b]), f"{obj.name}/{p}/")
                  for b in target_bodies for p in target_parts)
    return RetargetCfg(collision_min_distance=CONTACT_GAP, pressed_pairs=pairs if press else ())


def planted_feet(track: KeypointTrack, settle_frames: int = 10, speed: float = 0.005) -> np.ndarray:
    """(T, 2) feet to pin: the authored foot target has rested on the floor for
    ``settle_frames`` (so the solved foot has reached it before it is pinned in place)."""
    out = np.zeros((track.num_frames, 2), dtype=bool)
    for f, name in enumerate(("left_foot", "right_foot")):
        pos = track.positions[:, track.names.index(name)]
        vel = np.linalg.norm(np.diff(pos, axis=0, prepend=pos[:1]), axis=-1)
        still = (pos[:, 2] < 0.01) & (vel < speed)
        for t in range(track.num_frames):
            out[t, f] = bool(still[max(0, t - settle_frames) : t + 1].all()) and t >= settle_frames
    out[:settle_frames] = out[settle_frames]
    return out


def author(script: MotionScript, sketch: SketchModel | None = None) -> AuthoredClips:
    track, sketch_q = script_track(script, sketch)
    obj = script.object()
    poses = object_poses(script, track.num_frames)
    others = [o for o in script.objects if o.name != obj.name]
    if any(not o.fixed for o in others):
        raise ContactMimicError(
            f"motion {script.name}: only the target object '{obj.name}' may be free (the clip "
            "stores one object track); make the others fixed")
    m, res = _solve(script, obj, track, poses, sketch_q[0])
    labels = _labels(m, res.qpos, script, poses)
    parts = qualified_part_names(script.objects)
    target_cols = [_column(script, p) for p in script.target_parts]
    target = reference_contact_report(
        labels, g1.CONTACT_BODIES, parts, target_cols, script.target_bodies
    )
    on_part = reference_contact_report(labels, g1.CONTACT_BODIES, parts, target_cols)
    report: dict[str, Any] = {
        "name": script.name,
        "object": obj.name,
        **({"objects": [o.name for o in script.objects]} if others else {}),
        "fixed": obj.fixed,
        "frames": track.num_frames,
        "duration_s": (track.num_frames - 1) / script.fps,
        "target_parts": list(script.target_parts),
        "target_bodies": list(script.target_bodies),
        "ref_contact_bodies": on_part.mean_bodies,
        "ref_target_bodies": target.mean_bodies,
        "target_contact_fraction": target.contact_frame_fraction,
        "contact_fraction_per_body": {b: v for b, v in on_part.per_body.items() if v > 0},
        "max_penetration_m": float(max(0.0, -res.min_obstacle_distance.min())),
        "max_keypoint_error_m": float(np.nanmax(res.max_keypoint_error)),
        "max_foot_slide_m": float(np.nanmax(res.foot_slide)) if res.foot_slide.size else 0.0,
        **support_check(m, res.qpos, labels),
    }
    meta = {
        "name": script.name,
        "source": SOURCE,
        "variant": "original",
        "inflation_m": 0.0,
        "description": script.description,
        **scene_objects_metadata(script.objects, obj),
        "target_parts": target_cols,
        "target_bodies": list(script.target_bodies),
    }
    original = qpos_to_clip(
        m,
        res.qpos,
        script.fps,
        meta,
        object_name=obj.name,
        object_part_names=parts,
        object_pose=poses,
        contact_labels=labels,
    )
    far, far_reports = _far_variants(script, track, sketch_q[0], m, res, labels, meta, poses)
    report["inflations_m"] = list(script.inflations_m)
    report["far"] = far_reports
    return AuthoredClips(original, far, report)


def _far_variants(
    script: MotionScript,
    track: KeypointTrack,
    sketch_q0: np.ndarray,
    m: mujoco.MjModel,
    res: RetargetResult,
    labels: np.ndarray,
    meta: dict[str, object],
    poses: np.ndarray | None,
) -> tuple[dict[float, MotionClip], dict[str, dict[str, float]]]:
    """The far clip of each inflation of the script (re-solved around the inflated target
    parts, their target labels cleared) and its report, from the original's solution ``res``
    and ``labels``."""
    obj = script.object()
    parts = qualified_part_names(script.objects)
    target_cols = [_column(script, p) for p in script.target_parts]
    others = [o for o in script.objects if o.name != obj.name]
    far: dict[float, MotionClip] = {}
    far_reports: dict[str, dict[str, float]] = {}
    # A far motion never touches the object, so a free object stays where the motion
    # starts: the far pass is solved around it at rest and stores that (constant) track.
    rest = None if poses is None else np.repeat(poses[:1], track.num_frames, axis=0)
    body_idx = [g1.CONTACT_BODIES.index(b) for b in script.target_bodies]
    part_idx = [parts.index(c) for c in target_cols]
    own = [i for i, c in enumerate(parts) if len(others) == 0 or c.startswith(f"{obj.name}/")]
    for delta in script.inflations_m:
        inflated = obj.inflated(list(script.target_parts), delta)
        _, res_far = _solve(script, inflated, track, rest, sketch_q0, press=False)
        labels_far = _labels(m, res_far.qpos, script, rest)
        labels_far[np.ix_(range(labels_far.shape[0]), body_idx, part_idx)] = 0
        far_reports[far_key(delta)] = {
            "inflation_m": delta,
            **shift_report(m, res.qpos, res_far.qpos, labels, body_idx, part_idx),
            **far_report(m, res.qpos, res_far.qpos, obj, script, (poses, rest),
                         labels[..., own]),
            "far_max_penetration_m": float(max(0.0, -res_far.min_obstacle_distance.min())),
        }
        far[delta] = qpos_to_clip(
            m,
            res_far.qpos,
            script.fps,
            {**meta, "variant": "inflated", "inflation_m": delta},
            object_name=obj.name,
            object_part_names=parts,
            object_pose=rest,
            contact_labels=labels_far,
        )
    return far, far_reports
