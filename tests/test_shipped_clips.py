"""The shipped authored clips: valid files, contacts where the motion says, none in the far
variants, no penetration of the object (checked independently with mj_geomDistance)."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from contactmimic.motion.clip import MotionClip, load_clip
from contactmimic.motion.fk import clip_frame_qpos
from contactmimic.objects.mjcf import object_editor, set_object_pose
from contactmimic.objects.serialize import object_from_dict
from contactmimic.retarget.motions import MOTIONS
from contactmimic.robots.g1 import constants as g1
from contactmimic.sim.scene import SceneCfg, compile_scene

CLIPS = Path(__file__).resolve().parents[1] / "data" / "humoto_clips"
REPORT = json.loads((CLIPS / "report.json").read_text())


def snake(name: str) -> str:
    return name.lower().replace("-", "_")


def task_labels(clip: MotionClip) -> np.ndarray:
    """(T, target bodies, target parts) labels of the clip's own task pair."""
    b = [clip.contact_body_names.index(x) for x in clip.metadata["target_bodies"]]
    p = [clip.object_part_names.index(x) for x in clip.metadata["target_parts"]]
    assert clip.contact_labels is not None
    return clip.contact_labels[:, b][:, :, p]


def min_robot_object_distance(clip: MotionClip, stride: int = 5) -> float:
    obj = object_from_dict(clip.metadata["object"])
    m = compile_scene(SceneCfg(editors=(object_editor(obj),)))
    d = mujoco.MjData(m)
    robot = [g for g in range(m.ngeom) if m.geom_group[g] == g1.COLLISION_GROUP]
    objg = [g for g in range(m.ngeom) if m.geom(g).name.startswith(f"{obj.name}/")]
    worst = np.inf
    for t in range(0, clip.num_frames, stride):
        clip_frame_qpos(m, clip, t, d.qpos)
        if clip.object_pose is not None:
            set_object_pose(m, d, obj, clip.object_pose[t, :3], clip.object_pose[t, 3:])
        mujoco.mj_kinematics(m, d)
        for a in robot:
            for b in objg:
                worst = min(worst, mujoco.mj_geomDistance(m, d, a, b, 0.05, None))
    return float(worst)


@pytest.mark.parametrize("name", list(MOTIONS))
def test_original_clip_has_its_contact(name: str) -> None:
    clip = load_clip(CLIPS / f"{snake(name)}.npz", expected_joint_names=g1.JOINT_NAMES)
    assert clip.metadata["variant"] == "original" and "not HUMOTO" in clip.metadata["source"]
    assert 4.0 <= clip.duration <= 10.0
    labels = task_labels(clip)
    assert labels.any(axis=(1, 2)).mean() > 0.05, "the target contact must really occur"
    ref = labels.any(axis=2).sum(axis=1).mean()
    assert ref == pytest.approx(REPORT[name]["ref_target_bodies"], abs=1e-6)
    assert min_robot_object_distance(clip) > -0.01  # no penetration deeper than 1 cm


@pytest.mark.parametrize("name", [n for n in MOTIONS if REPORT[n]["inflation_m"] is not None])
def test_far_clip_keeps_away(name: str) -> None:
    clip = load_clip(CLIPS / f"{snake(name)}_far.npz", expected_joint_names=g1.JOINT_NAMES)
    delta = clip.metadata["inflation_m"]
    assert clip.metadata["variant"] == "inflated" and 0.05 <= delta <= 0.10
    assert not task_labels(clip).any()
    assert REPORT[name]["far_min_clearance_to_target_m"] >= delta
    assert min_robot_object_distance(clip) > -0.01


def test_sit_and_squat_has_pelvis_on_seat_within_1cm_while_seated() -> None:
    clip = load_clip(CLIPS / "sit_and_squat.npz")
    seated = task_labels(clip)[:, 0, 0].astype(bool)
    assert seated.sum() >= 50  # >= 1 s seated
    assert not (CLIPS / "sit_and_squat_far.npz").exists()
