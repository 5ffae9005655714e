"""Whole-body IK retargeting (contactmimic.retarget.ik): C MuJoCo + mink + DAQP on the CPU.

Every test solves a few frames of the G1 in a scene compiled from SceneCfg (floor + robot,
plus an obstacle box added by an editor) against keypoints with a known answer.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pytest

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import load_clip, save_clip
from contactmimic.motion.fk import robot_body_ids
from contactmimic.retarget.ik import (
    KeypointTrack,
    RetargetCfg,
    keypoints_from_qpos,
    qpos_to_clip,
    retarget,
)
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, compile_scene

FPS = 50.0


def _box_editor(
    name: str, centre: np.ndarray, half: float, mocap: bool = True
) -> Callable[[mujoco.MjSpec], None]:
    def edit(spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body(name=name, pos=list(centre), mocap=mocap)
        if not mocap:
            body.add_freejoint(name=f"{name}/free")
        body.add_geom(
            name=f"{name}/surface/0",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half, half, half],
            contype=1,
            conaffinity=1,
        )

    return edit


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return compile_scene(SceneCfg(robot=robot_cfg()))


def _stand(model: mujoco.MjModel) -> np.ndarray:
    return model.key_qpos[0].copy()


def _set_joints(model: mujoco.MjModel, q: np.ndarray, **angles: float) -> np.ndarray:
    q = q.copy()
    for name, value in angles.items():
        q[model.jnt_qposadr[model.joint(f"{name}_joint").id]] = value
    return q


def _joint_ranges(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ids = [model.joint(n).id for n in g1.JOINT_NAMES]
    return model.jnt_qposadr[ids], model.jnt_range[ids, 0], model.jnt_range[ids, 1]


def _body_xy(model: mujoco.MjModel, qpos: np.ndarray, body: str) -> np.ndarray:
    data = mujoco.MjData(model)
    out = []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out.append(data.body(body).xpos[:2].copy())
    return np.array(out)


def test_reaches_targets_of_a_known_pose(model: mujoco.MjModel) -> None:
    """Keypoints by FK of a known pose (arms raised, waist turned, base moved and turned):
    starting from the default stand, every keypoint ends within 2 cm in every frame."""
    base = _set_joints(
        model,
        _stand(model),
        left_shoulder_pitch=-1.2,
        left_shoulder_roll=0.5,
        left_elbow=0.2,
        right_shoulder_pitch=0.4,
        right_elbow=1.3,
        waist_yaw=0.35,
        waist_pitch=0.15,
    )
    yaw = 0.4
    base[:2] += (0.3, -0.2)
    base[3:7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    qpos = np.tile(base, (4, 1))
    for t in range(4):  # the left arm keeps moving
        qpos[t] = _set_joints(model, qpos[t], left_elbow=0.2 + 0.1 * t)
    track = keypoints_from_qpos(model, qpos, FPS)
    assert len(track.names) == 21 and set(track.orientations) == {"pelvis", "torso"}

    result = retarget(track, model)

    assert result.qpos.shape == (4, model.nq)
    assert np.all(np.isfinite(result.keypoint_error))
    assert result.max_keypoint_error.max() < 0.02, result.summary()
    assert result.qp_failures == 0
    assert np.all(result.min_obstacle_distance == np.inf)  # no obstacles in the scene
    assert result.min_floor_clearance.min() > -1e-3
    assert result.frames_per_second > 0


def test_box_obstacle_keeps_the_hand_outside() -> None:
    """The left-hand target moves into the middle of a box: with collision avoidance the
    hand geom stops at the surface (penetration < 1 cm, distance < 2 cm); without it the
    hand goes in."""
    m0 = compile_scene(SceneCfg(robot=robot_cfg()))
    data = mujoco.MjData(m0)
    data.qpos[:] = _stand(m0)
    mujoco.mj_kinematics(m0, data)
    palm = data.site("left_palm").xpos.copy()
    wrist = data.body("left_wrist_yaw_link").xpos.copy()
    centre = palm + np.array([0.25, 0.0, 0.0])  # near face 15 cm in front of the palm
    model = compile_scene(SceneCfg(robot=robot_cfg(), editors=[_box_editor("crate", centre, 0.1)]))

    T = 6
    track = keypoints_from_qpos(model, np.tile(_stand(model), (T, 1)), FPS)
    pos = track.positions.copy()
    shift = np.minimum(np.arange(T) / 3.0, 1.0)[:, None] * np.array([0.25, 0.0, 0.0])
    pos[:, track.names.index("left_hand")] = palm + shift  # ends at the box centre
    pos[:, track.names.index("left_wrist")] = wrist + shift
    track = KeypointTrack(FPS, track.names, pos, track.orientations)

    hand, box = model.geom("left_hand_collision").id, model.geom("crate/surface/0").id

    def hand_distance(qpos: np.ndarray) -> np.ndarray:
        d = mujoco.MjData(model)
        out = []
        for q in qpos:
            d.qpos[:] = q
            mujoco.mj_kinematics(model, d)
            out.append(mujoco.mj_geomDistance(model, d, hand, box, 1.0, None))
        return np.array(out)

    result = retarget(track, model, obstacle_geoms=["crate/surface/0"])
    dist = hand_distance(result.qpos)
    assert dist.min() > -0.01, dist
    assert dist[-1] < 0.02, dist  # as close as the minimum distance allows
    assert result.min_obstacle_distance.min() > -0.01
    np.testing.assert_allclose(result.min_obstacle_distance[-1], dist[-1], atol=1e-6)

    by_object = retarget(track, model, objects=["crate"])  # geoms found by name prefix
    np.testing.assert_allclose(by_object.qpos, result.qpos, atol=1e-9)

    free = retarget(track, model, RetargetCfg(collision_avoidance=False), ["crate/surface/0"])
    assert hand_distance(free.qpos)[-1] < -0.05  # the test does push the hand inside


def test_a_pressed_pair_rests_press_depth_into_the_obstacle() -> None:
    """The hand driven into a box stops ``collision_min_distance`` outside it, or, as a
    pressed pair (kept off the box's twin shrunk by 3 mm), 2 mm inside it with a 1 mm gap;
    the other hand, not pressed, keeps the gap from the same box."""
    from contactmimic.objects.mjcf import object_editor, pressed_twin_editor
    from contactmimic.objects.parts import ObjectCfg, PrimitiveGeom

    m0 = compile_scene(SceneCfg(robot=robot_cfg()))
    data = mujoco.MjData(m0)
    data.qpos[:] = _stand(m0)
    mujoco.mj_kinematics(m0, data)
    hands = {s: (data.site(f"{s}_palm").xpos.copy(), data.body(f"{s}_wrist_yaw_link").xpos.copy())
             for s in ("left", "right")}
    mid = 0.5 * (hands["left"][0] + hands["right"][0])
    crate = ObjectCfg(name="crate", kind="box", pos=tuple(mid + np.array([0.3, 0.0, 0.0])),
                      parts={"surface": (PrimitiveGeom("box", (0.15, 0.4, 0.1)),)})
    model = compile_scene(SceneCfg(robot=robot_cfg(), editors=[object_editor(crate),
                                            pressed_twin_editor(crate, ["surface"], 0.003)]))
    T = 6
    track = keypoints_from_qpos(model, np.tile(_stand(model), (T, 1)), FPS)
    pos = track.positions.copy()
    shift = np.minimum(np.arange(T) / 3.0, 1.0)[:, None] * np.array([0.3, 0.0, 0.0])
    for side, (palm, wrist) in hands.items():
        pos[:, track.names.index(f"{side}_hand")] = palm + shift
        pos[:, track.names.index(f"{side}_wrist")] = wrist + shift
    track = KeypointTrack(FPS, track.names, pos, track.orientations)
    box = model.geom("crate/surface/0").id

    def final_distances(cfg: RetargetCfg) -> dict[str, float]:
        q = retarget(track, model, cfg, objects=["crate"]).qpos[-1]
        d = mujoco.MjData(model)
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        return {s: float(mujoco.mj_geomDistance(model, d, model.geom(f"{s}_hand_collision").id,
                                                 box, 1.0, None)) for s in hands}

    kept = final_distances(RetargetCfg(collision_min_distance=0.001))
    left_on_box = (("left_hand_collision",), "crate/surface/")
    pressed = final_distances(RetargetCfg(collision_min_distance=0.001,
                                          pressed_pairs=(left_on_box,)))
    for side in hands:
        assert abs(kept[side] - 0.001) < 5e-4, kept
    assert abs(pressed["left"] + 0.002) < 5e-4, pressed
    assert abs(pressed["right"] - 0.001) < 5e-4, pressed
    with pytest.raises(ContactMimicError, match="no geom is named table/"):
        retarget(track, model, RetargetCfg(pressed_pairs=((("left_hand_collision",), "table/"),)),
                 objects=["crate"])


def test_planted_foot_does_not_slide(model: mujoco.MjModel) -> None:
    """Still foot keypoints with mocap-like jitter (3 mm) and moving upper-body targets: the
    feet are planted from frame 1 on and slide < 5 mm in total; unplanted, they follow
    the jitter."""
    T = 12
    rng = np.random.default_rng(0)
    qpos = np.tile(_stand(model), (T, 1))
    for t in range(T):
        s = t / (T - 1)
        qpos[t] = _set_joints(
            model,
            qpos[t],
            left_shoulder_pitch=0.2 - 1.0 * s,
            right_shoulder_pitch=0.2 - 0.6 * s,
            left_elbow=0.6 - 0.4 * s,
            waist_yaw=0.3 * s,
            waist_pitch=0.2 * s,
        )
    track = keypoints_from_qpos(model, qpos, FPS)
    pos = track.positions.copy()
    feet = [i for i, n in enumerate(track.names) if n.split("_")[-1] in ("ankle", "foot", "toe")]
    pos[:, feet] += rng.uniform(-0.003, 0.003, size=(T, 1, 3))
    for n in ("left_hand", "right_hand", "left_wrist", "right_wrist"):
        pos[:, track.names.index(n)] += np.linspace(0, 1, T)[:, None] * np.array([0.2, 0, -0.1])
    track = KeypointTrack(FPS, track.names, pos, track.orientations)

    result = retarget(track, model)
    assert result.foot_names == ("left", "right")
    assert result.planted[1:].all() and not result.planted[0].any()
    for body in g1.FEET_BODIES:
        xy = _body_xy(model, result.qpos, body)
        assert np.linalg.norm(np.diff(xy, axis=0), axis=1).sum() < 0.005
    assert result.foot_slide.sum() < 0.005
    assert result.min_floor_clearance.min() > -1e-3

    unplanted = retarget(track, model, RetargetCfg(foot_planting=False))
    assert not unplanted.planted.any()
    path = np.linalg.norm(
        np.diff(_body_xy(model, unplanted.qpos, g1.FEET_BODIES[0]), axis=0), axis=1
    )
    assert path.sum() > 0.005  # without planting the foot follows the jitter

    forced = retarget(track, model, plant=np.zeros((T, 2), dtype=bool))  # override: never
    assert not forced.planted.any()


def test_joint_limits_respected(model: mujoco.MjModel) -> None:
    """Targets from a pose outside the joint ranges: every solved joint stays in range,
    and the limits are active (the solver would have left them)."""
    beyond = _set_joints(
        model,
        _stand(model),
        left_elbow=-1.6,  # range -1.047 .. 2.094
        right_elbow=-1.6,
        waist_roll=0.8,  # range -0.52 .. 0.52
        left_wrist_pitch=2.2,  # range -1.614 .. 1.614
        left_shoulder_roll=-1.9,  # range -1.588 .. 2.2515
    )
    qpos = np.tile(beyond, (3, 1))
    track = keypoints_from_qpos(model, qpos, FPS)
    result = retarget(track, model)
    adr, lo, hi = _joint_ranges(model)
    joints = result.qpos[:, adr]
    assert np.all(joints >= lo - 1e-6) and np.all(joints <= hi + 1e-6)
    at_limit = np.isclose(joints[-1], lo, atol=1e-2) | np.isclose(joints[-1], hi, atol=1e-2)
    assert at_limit.sum() >= 2, joints[-1]

    unlimited = retarget(track, model, RetargetCfg(joint_limits=False))
    out = unlimited.qpos[:, adr]
    assert np.any(out < lo - 1e-3) or np.any(out > hi + 1e-3)


def test_qpos_to_clip_passes_load_clip(tmp_path: Path) -> None:
    """Solved qpos of a scene with a free object -> MotionClip -> save -> load_clip: valid v1,
    the 30 robot bodies only (object excluded), body poses = FK, object pose from FK."""
    centre = np.array([0.6, 0.4, 0.1])
    model = compile_scene(SceneCfg(robot=robot_cfg(),
                                   editors=[_box_editor("crate", centre, 0.1, mocap=False)]))
    assert model.nq == 36 + 7
    T = 5
    qpos = np.tile(model.key_qpos[0], (T, 1))
    for t in range(T):
        qpos[t] = _set_joints(model, qpos[t], left_elbow=0.6 + 0.1 * t)
    robot_kp = keypoints_from_qpos(model, qpos, FPS)
    result = retarget(robot_kp, model, objects=["crate"])
    assert result.qp_failures == 0

    labels = np.zeros((T, len(g1.CONTACT_BODIES), 1), dtype=np.uint8)
    labels[2:, g1.CONTACT_BODIES.index("left_wrist_yaw_link"), 0] = 1
    clip = qpos_to_clip(
        model,
        result.qpos,
        FPS,
        {"source": "test: retarget", "description": "elbow bend"},
        object_name="crate",
        object_part_names=("surface",),
        object_body="crate",
        contact_labels=labels,
    )
    path = save_clip(clip, tmp_path / "retargeted.npz")
    loaded = load_clip(path, expected_joint_names=g1.JOINT_NAMES)

    g1_model = mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))
    assert loaded.body_names == tuple(g1_model.body(i).name for i in range(1, g1_model.nbody))
    assert loaded.num_frames == T and loaded.fps == FPS
    assert loaded.metadata["source"] == "test: retarget"
    assert loaded.metadata["format_version"] == 1 and loaded.metadata["variant"] == "original"
    assert loaded.object_name == "crate" and loaded.object_part_names == ("surface",)
    np.testing.assert_allclose(loaded.object_pose[:, :3], np.tile(centre, (T, 1)), atol=1e-6)
    np.testing.assert_array_equal(loaded.contact_labels, labels)
    assert loaded.contact_command[:, g1.CONTACT_BODIES.index("left_wrist_yaw_link")].sum() == 3

    ids = robot_body_ids(model, g1.ROOT_BODY)
    data = mujoco.MjData(model)
    adr, _, _ = _joint_ranges(model)
    for t in range(T):
        data.qpos[:] = result.qpos[t]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(loaded.body_pos_w[t], data.xpos[ids], atol=1e-6)
        np.testing.assert_allclose(loaded.joint_pos[t], result.qpos[t, adr], atol=1e-6)
    np.testing.assert_allclose(loaded.root_pos, loaded.body_pos_w[:, 0])
    # The elbow bends 0.1 rad per frame: finite-difference velocity 5 rad/s.
    elbow = g1.JOINT_NAMES.index("left_elbow_joint")
    np.testing.assert_allclose(loaded.joint_vel[1:-1, elbow], 5.0, atol=0.5)


def test_track_validation_and_weights(model: mujoco.MjModel) -> None:
    with pytest.raises(ContactMimicError, match="expected"):
        KeypointTrack(FPS, ("pelvis", "torso"), np.zeros((3, 3, 3)))
    with pytest.raises(ContactMimicError, match="not a keypoint"):
        KeypointTrack(FPS, ("pelvis",), np.zeros((3, 1, 3)), {"torso": np.ones((3, 4))})
    with pytest.raises(ContactMimicError, match="weights"):
        KeypointTrack(FPS, ("pelvis",), np.zeros((3, 1, 3)), weights=-np.ones((3, 1)))
    bad = KeypointTrack(FPS, ("nose",), np.zeros((2, 1, 3)))
    with pytest.raises(ContactMimicError, match="keypoint_frames"):
        retarget(bad, model)

    track = keypoints_from_qpos(model, np.tile(_stand(model), (2, 1)), FPS)
    weights = np.ones((2, len(track.names)))
    k = track.names.index("right_hand")
    weights[:, k] = 0.0
    pos = track.positions.copy()
    pos[:, k] += 5.0  # far away, but ignored
    weighted = KeypointTrack(FPS, track.names, pos, track.orientations, weights)
    result = retarget(weighted, model)
    assert np.isnan(result.keypoint_error[:, k]).all()
    assert result.max_keypoint_error.max() < 0.02
