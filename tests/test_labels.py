"""Reference contact-label extraction on crafted G1 poses next to a chair (C MuJoCo).

The G1 stands upright (all joints 0) with its root at (x, 0, z). Its pelvis collision
capsule (radius 0.075, axis along y, 11.5 cm below the pelvis origin) then has its lowest
point at z - 0.19 and its back at x - 0.075. The default chair (origin at the world origin)
has its seat top at z = 0.45 and the front face of its backrest at x = -0.195."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from contactmimic.errors import ContactMimicError
from contactmimic.objects import make_chair, object_editor, object_qpos_adr
from contactmimic.retarget.labels import (
    conditioning_labels,
    contact_counts,
    contact_distances,
    extend_over_approach,
    extract_contact_labels,
    labels_from_distances,
    origin_distances,
    reference_contact_report,
)
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, compile_scene

SEAT_TOP = 0.45
BACKREST_FRONT = -0.195
PELVIS_DROP = 0.19  # pelvis origin -> lowest point of its capsule
PELVIS_BACK = 0.075  # pelvis origin -> back of its capsule
PELVIS = g1.CONTACT_BODIES.index("pelvis")
SEAT, BACKREST, LEGS = 0, 1, 2

CHAIR = make_chair()
FREE_CHAIR = make_chair(fixed=False)


@pytest.fixture(scope="module")
def fixed_model() -> mujoco.MjModel:
    return compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(CHAIR),)))


@pytest.fixture(scope="module")
def free_model() -> mujoco.MjModel:
    return compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(FREE_CHAIR),)))


def robot_qpos(x: float, z: float) -> np.ndarray:
    """G1 qpos (36): root at (x, 0, z), upright, all joints 0."""
    q = np.zeros(7 + g1.NUM_JOINTS)
    q[[0, 2, 3]] = (x, z, 1.0)
    return q


def seat_gap_pose(gap: float, x: float = 0.05) -> np.ndarray:
    return robot_qpos(x, SEAT_TOP + PELVIS_DROP + gap)


def corner_pose(seat_gap: float, back_gap: float) -> np.ndarray:
    """Pelvis capsule seat_gap above the seat and back_gap in front of the backrest."""
    return robot_qpos(BACKREST_FRONT + PELVIS_BACK + back_gap, SEAT_TOP + PELVIS_DROP + seat_gap)


def test_pelvis_on_seat_is_labelled_and_chair_moved_away_is_not(
    fixed_model: mujoco.MjModel,
) -> None:
    qpos = np.stack([seat_gap_pose(0.005), seat_gap_pose(-0.003)])  # 5 mm above, 3 mm into
    labels = extract_contact_labels(fixed_model, qpos, CHAIR)
    assert labels.shape == (2, len(g1.CONTACT_BODIES), 3) and labels.dtype == np.uint8
    assert labels[:, PELVIS].tolist() == [[1, 0, 0], [1, 0, 0]]
    assert labels.sum(axis=2).max() <= 1  # one part per body per frame
    dist = contact_distances(fixed_model, qpos, CHAIR)
    assert dist[:, PELVIS, SEAT] == pytest.approx([0.005, -0.003], abs=1e-9)
    # the same poses with the chair lowered by 2 cm: 2.5 cm gap -> no contact
    lowered = np.array([0.0, 0.0, -0.02, 1.0, 0.0, 0.0, 0.0])
    moved = extract_contact_labels(fixed_model, qpos[:1], CHAIR, object_pose=lowered)
    assert moved[0, PELVIS].tolist() == [0, 0, 0]
    # ... and with the pelvis moved forward until its capsule is 2 cm past the seat front
    away = extract_contact_labels(
        fixed_model, seat_gap_pose(0.005, x=0.225 + PELVIS_BACK + 0.02)[None], CHAIR
    )
    assert away[0, PELVIS].tolist() == [0, 0, 0]
    # the threshold is a parameter
    strict = extract_contact_labels(fixed_model, qpos[:1], CHAIR, threshold=0.004)
    assert strict[0, PELVIS].tolist() == [0, 0, 0]


def test_body_near_two_parts_gets_only_the_nearest(fixed_model: mujoco.MjModel) -> None:
    qpos = np.stack([corner_pose(0.003, 0.008), corner_pose(0.008, 0.003)])
    dist = contact_distances(fixed_model, qpos, CHAIR)
    assert dist[0, PELVIS, :2] == pytest.approx([0.003, 0.008], abs=1e-9)
    assert dist[1, PELVIS, :2] == pytest.approx([0.008, 0.003], abs=1e-9)
    labels = extract_contact_labels(fixed_model, qpos, CHAIR)
    assert labels[0, PELVIS].tolist() == [1, 0, 0]  # seat is nearer
    assert labels[1, PELVIS].tolist() == [0, 1, 0]  # backrest is nearer


def test_free_object_pose_from_qpos_or_argument(
    fixed_model: mujoco.MjModel, free_model: mujoco.MjModel
) -> None:
    robot = np.stack([seat_gap_pose(0.005), corner_pose(0.008, 0.003), seat_gap_pose(0.03)])
    expected = extract_contact_labels(fixed_model, robot, CHAIR)
    # robot-only qpos: the object sits at FREE_CHAIR.pos
    assert np.array_equal(extract_contact_labels(free_model, robot, FREE_CHAIR), expected)
    # full qpos with the chair's free joint
    adr = object_qpos_adr(free_model, FREE_CHAIR)
    full = np.zeros((3, free_model.nq))
    keep = np.r_[0:adr, adr + 7 : free_model.nq]
    full[:, keep] = robot
    full[:, adr : adr + 7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    assert np.array_equal(extract_contact_labels(free_model, full, FREE_CHAIR), expected)
    # the chair in qpos lowered by 2 cm: the seat contact of frame 0 goes away
    full[:, adr + 2] = -0.02
    lowered = extract_contact_labels(free_model, full, FREE_CHAIR)
    assert lowered[0, PELVIS].tolist() == [0, 0, 0]
    # an explicit per-frame object pose overrides the one in qpos
    poses = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (3, 1))
    assert np.array_equal(
        extract_contact_labels(free_model, full, FREE_CHAIR, object_pose=poses), expected
    )


def test_labels_from_distances_rule() -> None:
    d = np.array([[[0.005, 0.002, 0.3], [0.004, 0.004, 0.3], [0.02, 0.05, 0.015]]])
    lab = labels_from_distances(d, threshold=0.01)
    assert lab.tolist() == [[[0, 1, 0], [1, 0, 0], [0, 0, 0]]]  # nearest; tie -> first part
    assert conditioning_labels(lab).tolist() == [[1, 1, 0]]


def test_counts_and_reference_report() -> None:
    bodies = ("pelvis", "left_wrist_yaw_link", "right_wrist_yaw_link")
    parts = ("top", "legs")
    labels = np.zeros((4, 3, 2), dtype=np.uint8)
    labels[0, 1, 0] = labels[0, 2, 0] = 1  # both hands on the top
    labels[1, 1, 0] = 1  # one hand on the top
    labels[2, 0, 1] = 1  # pelvis on a leg (not the target part)
    counts = contact_counts(labels, parts)
    assert counts == {"top": pytest.approx(0.75), "legs": pytest.approx(0.25)}
    rep = reference_contact_report(labels, bodies, parts, target_parts=("top",))
    assert rep.mean_bodies == pytest.approx(0.75)
    assert rep.contact_frame_fraction == pytest.approx(0.5)
    assert rep.per_body == {"pelvis": 0.0, "left_wrist_yaw_link": 0.5, "right_wrist_yaw_link": 0.25}
    assert rep.num_frames == 4
    both = reference_contact_report(labels, bodies, parts, ("top", "legs"), ("pelvis",))
    assert both.mean_bodies == pytest.approx(0.25)
    with pytest.raises(ContactMimicError, match="target_parts"):
        reference_contact_report(labels, bodies, parts, ("seat",))


def test_bad_inputs_raise_clear_errors(fixed_model: mujoco.MjModel) -> None:
    with pytest.raises(ContactMimicError, match="columns"):
        extract_contact_labels(fixed_model, np.zeros((2, 10)), CHAIR)
    with pytest.raises(ContactMimicError, match="not in the model"):
        extract_contact_labels(
            fixed_model, seat_gap_pose(0.0)[None], CHAIR, ("pelvis",), {"pelvis": ("nope",)}
        )
    with pytest.raises(ContactMimicError, match="object_pose"):
        extract_contact_labels(
            fixed_model, seat_gap_pose(0.0)[None], CHAIR, object_pose=np.zeros(3)
        )


def test_origin_distance_is_the_pelvis_height_over_the_seat(fixed_model: mujoco.MjModel) -> None:
    """d(b, p) from the body origin, by hand: the pelvis origin sits PELVIS_DROP above the
    bottom of its capsule, so over the seat it is PELVIS_DROP + gap above the seat's top."""
    qpos = np.stack([seat_gap_pose(0.005), seat_gap_pose(0.02)])
    d = origin_distances(fixed_model, qpos, CHAIR)
    assert d.shape == (2, len(g1.CONTACT_BODIES), 3)
    assert d[:, PELVIS, SEAT] == pytest.approx([PELVIS_DROP + 0.005, PELVIS_DROP + 0.02],
                                               abs=1e-6)


def test_approach_and_release_are_labelled_with_their_contact() -> None:
    """By hand, one body and two parts over 8 frames: the run of frames whose origin stays
    within 5 cm of part 0 and holds a labelled frame is labelled, except where the body
    touches part 1; a run within 5 cm with no contact in it stays unlabelled."""
    labels = np.zeros((8, 1, 2), dtype=np.uint8)
    labels[3, 0, 0] = 1  # contact with part 0 at frame 3
    labels[1, 0, 1] = 1  # and with part 1 at frame 1
    d = np.full((8, 1, 2), 0.2)
    d[1:6, 0, 0] = [0.04, 0.03, 0.0, 0.02, 0.045]  # approach 1-2, contact 3, release 4-5
    d[7, 0, 0] = 0.01  # near again at the end, without contact
    out = extend_over_approach(labels, d, approach=0.05)
    assert out[:, 0, 0].tolist() == [0, 0, 1, 1, 1, 1, 0, 0]  # frame 1 is on part 1
    assert out[:, 0, 1].tolist() == labels[:, 0, 1].tolist()
    assert extend_over_approach(labels, d, approach=0.0).tolist() == labels.tolist()
