"""The shipped authored clips: valid files, contacts where the motion says (a seated G1 on
its pelvis and thighs, a leaning one on its chest and upper arms), none in the far variants
(5 / 7.5 / 10 cm), no penetration of the object (checked independently with
mj_geomDistance)."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from contactmimic.motion.clip import MotionClip, load_clip
from contactmimic.motion.far_variants import far_clip_stem
from contactmimic.motion.fk import clip_frame_qpos
from contactmimic.objects.mjcf import object_editor, set_object_pose
from contactmimic.objects.serialize import object_from_dict, scene_objects_from_metadata
from contactmimic.retarget.motions import MOTIONS
from contactmimic.retarget.pipeline import far_key
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, compile_scene
from contactmimic.tasks.contact.settings import registered_motions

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
    """The smallest robot-object distance over the clip, against every object of its scene."""
    obj = object_from_dict(clip.metadata["object"])
    objects = scene_objects_from_metadata(clip.metadata)
    m = compile_scene(SceneCfg(robot=robot_cfg(), editors=tuple(object_editor(o) for o in objects)))
    d = mujoco.MjData(m)
    robot = [g for g in range(m.ngeom) if m.geom_group[g] == g1.COLLISION_GROUP]
    objg = [g for g in range(m.ngeom)
            if any(m.geom(g).name.startswith(f"{o.name}/") for o in objects)]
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
    p = [clip.object_part_names.index(x) for x in clip.metadata["target_parts"]]
    on_part = clip.contact_labels[:, :, p].any(axis=2).sum(axis=1).mean()
    assert on_part == pytest.approx(REPORT[name]["ref_contact_bodies"], abs=1e-6)
    assert min_robot_object_distance(clip) > -0.01  # no penetration deeper than 1 cm


FAR = [(n, d) for n in MOTIONS for d in REPORT[n]["inflations_m"]]


@pytest.mark.parametrize(("name", "delta"), FAR, ids=[f"{n}-{far_key(d)}" for n, d in FAR])
def test_far_clip_keeps_away(name: str, delta: float) -> None:
    path = CLIPS / f"{far_clip_stem(snake(name), delta)}.npz"
    clip = load_clip(path, expected_joint_names=g1.JOINT_NAMES)
    assert clip.metadata["variant"] == "inflated"
    assert clip.metadata["inflation_m"] == pytest.approx(delta)
    assert not task_labels(clip).any()
    assert REPORT[name]["far"][far_key(delta)]["far_min_clearance_to_target_m"] >= delta
    assert min_robot_object_distance(clip) > -0.01
    # the far motion never touches the object: a free one rests where the motion starts
    if clip.object_pose is not None:
        assert np.ptp(clip.object_pose, axis=0).max() == 0.0


def test_every_contact_motion_ships_the_paper_range_of_far_variants() -> None:
    for name in MOTIONS:
        want = [] if name == "Sit-And-Squat" else [0.05, 0.075, 0.10]
        assert REPORT[name]["inflations_m"] == pytest.approx(want)
        assert sorted(CLIPS.glob(f"{snake(name)}_far*.npz")) == sorted(
            CLIPS / f"{far_clip_stem(snake(name), d)}.npz" for d in want)


def test_the_contact_family_trains_on_every_authored_motion() -> None:
    """The authoring scripts (``retarget/motions.py``) and the contact family's motions
    (``registered_motions``) are the same motions: each task trains on the clip its script
    writes, with the far variants shipped beside it."""
    motions = {m.name: m for m in registered_motions()}
    assert sorted(motions) == sorted(MOTIONS)
    for name, m in motions.items():
        assert Path(m.clip) == Path("data/humoto_clips") / f"{snake(name)}.npz"
        assert (m.far_clip is None) == (not REPORT[name]["inflations_m"]), name


def seated_on(clip: MotionClip, bodies: list[str], part: str) -> np.ndarray:
    """(T,) frames where every one of ``bodies`` is labelled on ``part``."""
    b = [clip.contact_body_names.index(x) for x in bodies]
    assert clip.contact_labels is not None
    return clip.contact_labels[:, b, clip.object_part_names.index(part)].all(axis=1)


def test_sit_and_squat_rests_on_pelvis_and_both_thighs() -> None:
    clip = load_clip(CLIPS / "sit_and_squat.npz")
    thighs = ["pelvis", "left_hip_roll_link", "right_hip_roll_link"]
    assert seated_on(clip, thighs, "seat").sum() >= 100  # >= 2 s on pelvis and both thighs
    assert not list(CLIPS.glob("sit_and_squat_far*.npz"))


@pytest.mark.parametrize("name", ["Lean-Backrest-I", "Lean-Backrest-II"])
def test_leaning_back_rests_chest_and_both_upper_arms_on_the_backrest(name: str) -> None:
    clip = load_clip(CLIPS / f"{snake(name)}.npz")
    back = ["torso_link", "left_shoulder_roll_link", "right_shoulder_roll_link"]
    assert seated_on(clip, back, "backrest").sum() >= 25  # >= 0.5 s leaning on all three
    assert seated_on(clip, ["left_hip_roll_link", "right_hip_roll_link"], "seat").sum() >= 100


def test_seated_at_the_table_rests_both_hands_on_the_top_most_of_the_clip() -> None:
    clip = load_clip(CLIPS / "sit_front_table.npz")
    hands = seated_on(clip, ["left_wrist_yaw_link", "right_wrist_yaw_link"], "table/top")
    assert hands.mean() > 0.5
