"""Motion clip format v1: the shipped stand_squat clip and the loader's validation."""

from __future__ import annotations

import importlib.util
import json
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pytest

from contactmimic.errors import ClipFormatError
from contactmimic.motion.clip import (
    MotionClip,
    default_metadata,
    load_clip,
    load_clip_metadata,
    save_clip,
)
from contactmimic.robots.g1 import constants as g1

REPO = Path(__file__).resolve().parents[1]
CLIP_PATH = REPO / "data" / "humoto_clips" / "stand_squat.npz"
TOOL_PATH = REPO / "tools" / "make_stand_squat_clip.py"


@pytest.fixture(scope="module")
def clip() -> MotionClip:
    return load_clip(CLIP_PATH, expected_joint_names=g1.JOINT_NAMES)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))


@pytest.fixture()
def raw() -> dict[str, np.ndarray]:
    with np.load(CLIP_PATH, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _set_qpos(model: mujoco.MjModel, data: mujoco.MjData, clip: MotionClip, t: int) -> None:
    data.qpos[:] = 0.0
    data.qpos[:3] = clip.root_pos[t]
    data.qpos[3:7] = clip.root_quat[t]
    for i, name in enumerate(clip.joint_names):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = clip.joint_pos[t, i]
    mujoco.mj_kinematics(model, data)


def _foot_geoms(model: mujoco.MjModel) -> list[int]:
    feet = {model.body(n).id for n in g1.FEET_BODIES}
    return [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] in feet
        and model.geom_contype[g]
        and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    ]


def test_shipped_clip_basics(clip: MotionClip, model: mujoco.MjModel) -> None:
    assert CLIP_PATH.stat().st_size < 1_000_000
    assert clip.fps == 50.0
    assert clip.joint_names == tuple(g1.JOINT_NAMES) and len(clip.joint_names) == 29
    assert clip.joint_pos.shape == (clip.num_frames, 29) and clip.joint_pos.dtype == np.float32
    assert clip.num_frames == 401 and clip.duration == pytest.approx(8.0)
    assert clip.body_names == tuple(model.body(i).name for i in range(1, model.nbody))
    assert clip.body_names[0] == "pelvis"
    assert clip.contact_body_names == tuple(g1.CONTACT_BODIES)
    assert clip.contact_labels is None and clip.object_pose is None and clip.object_name == ""
    assert clip.contact_command.shape == (clip.num_frames, len(g1.CONTACT_BODIES))
    assert not clip.contact_command.any()
    meta = clip.metadata
    assert meta["format_version"] == 1 and meta["variant"] == "original"
    assert meta["source"] == "authored: tools/make_stand_squat_clip.py"
    # It starts and ends in the default standing pose and squats in between.
    np.testing.assert_allclose(clip.joint_pos[0], g1.DEFAULT_JOINT_POS, atol=1e-6)
    np.testing.assert_allclose(clip.joint_pos[-1], g1.DEFAULT_JOINT_POS, atol=1e-6)
    knee = clip.joint_pos[:, g1.JOINT_NAMES.index("left_knee_joint")]
    assert knee.max() == pytest.approx(1.6, abs=1e-4)
    assert clip.root_pos[:, 2].min() < clip.root_pos[0, 2] - 0.1


def test_round_trip(clip: MotionClip, tmp_path: Path) -> None:
    out = save_clip(clip, tmp_path / "copy.npz")
    back = load_clip(out, expected_joint_names=g1.JOINT_NAMES)
    for key, value in vars(clip).items():
        other = getattr(back, key)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, other, err_msg=key)
            assert value.dtype == other.dtype, key
        else:
            assert value == other, key


def test_quantized_save_rounds_to_the_grid_and_is_smaller(clip: MotionClip,
                                                           tmp_path: Path) -> None:
    from contactmimic.motion.clip import QUANTUM_POSE, QUANTUM_VELOCITY

    plain = save_clip(clip, tmp_path / "plain.npz")
    small = save_clip(clip, tmp_path / "small.npz", quantize=True)
    back = load_clip(small, expected_joint_names=g1.JOINT_NAMES)
    assert small.stat().st_size < 0.8 * plain.stat().st_size
    for name, q in (("joint_pos", QUANTUM_POSE), ("body_pos_w", QUANTUM_POSE),
                    ("body_quat_w", QUANTUM_POSE), ("body_lin_vel_w", QUANTUM_VELOCITY)):
        a, b = getattr(clip, name).astype(np.float64), getattr(back, name).astype(np.float64)
        assert np.abs(a - b).max() <= q / 2 + 1e-7, name  # rounded, not truncated
        assert np.allclose(np.round(b / q), b / q, atol=1e-3), name  # on the grid
        assert not np.array_equal(a, b), name
    assert np.array_equal(clip.contact_command, back.contact_command)


def test_round_trip_with_object_and_labels(clip: MotionClip, tmp_path: Path) -> None:
    T, nb = clip.num_frames, len(clip.contact_body_names)
    labels = np.zeros((T, nb, 2), dtype=np.uint8)
    labels[10:20, 0, 1] = 1
    pose = np.tile(np.array([1.0, 0.0, 0.45, 1.0, 0.0, 0.0, 0.0], np.float32), (T, 1))
    with_obj = MotionClip(
        **{
            **vars(clip),
            "object_name": "chair",
            "object_part_names": ("seat", "backrest"),
            "object_pose": pose,
            "contact_labels": labels,
            "metadata": default_metadata(variant="inflated", inflation_m=0.05),
        }
    )
    back = load_clip(save_clip(with_obj, tmp_path / "obj.npz"))
    assert back.object_part_names == ("seat", "backrest") and back.object_name == "chair"
    np.testing.assert_array_equal(back.contact_labels, labels)
    np.testing.assert_array_equal(back.object_pose, pose)
    assert back.contact_command.dtype == np.uint8
    np.testing.assert_array_equal(back.contact_command, labels.max(axis=2))
    assert back.metadata["inflation_m"] == 0.05
    # the metadata alone (task configs read the object description this way)
    assert load_clip_metadata(tmp_path / "obj.npz") == back.metadata


def test_bodies_match_forward_kinematics(clip: MotionClip, model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    pelvis = clip.body_names.index("pelvis")
    np.testing.assert_array_equal(clip.root_pos, clip.body_pos_w[:, pelvis])
    np.testing.assert_array_equal(clip.root_quat, clip.body_quat_w[:, pelvis])
    for t in range(0, clip.num_frames, 20):
        _set_qpos(model, data, clip, t)
        np.testing.assert_allclose(clip.body_pos_w[t], data.xpos[1:], atol=1e-5)
        np.testing.assert_allclose(clip.body_quat_w[t], data.xquat[1:], atol=1e-5)


def test_feet_flat_on_the_ground(clip: MotionClip, model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    geoms = _foot_geoms(model)
    assert len(geoms) == 2
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    for t in range(clip.num_frames):
        _set_qpos(model, data, clip, t)
        for g in geoms:
            corners = (
                data.geom_xpos[g] + (signs * model.geom_size[g]) @ data.geom_xmat[g].reshape(3, 3).T
            )
            sole = np.sort(corners[:, 2])[:4]  # the four bottom corners
            assert np.all(np.abs(sole) < 0.01), (t, model.geom(g).name, sole)
    feet = clip.body_indices(g1.FEET_BODIES)
    # The feet neither slide nor lift: the ankle_roll_link origins stay put.
    drift = np.abs(clip.body_pos_w[:, feet] - clip.body_pos_w[:1, feet]).max()
    assert drift < 1e-3


def test_finite_differences_consistent(clip: MotionClip) -> None:
    dt = 1.0 / clip.fps
    np.testing.assert_allclose(clip.joint_vel, np.gradient(clip.joint_pos, dt, axis=0), atol=1e-3)
    np.testing.assert_allclose(
        clip.body_lin_vel_w, np.gradient(clip.body_pos_w, dt, axis=0), atol=1e-3
    )
    pelvis = clip.body_names.index("pelvis")
    np.testing.assert_array_equal(clip.root_lin_vel, clip.body_lin_vel_w[:, pelvis])
    np.testing.assert_array_equal(clip.root_ang_vel, clip.body_ang_vel_w[:, pelvis])
    # Angular velocity: cross-check with MuJoCo's quaternion difference (local -> world).
    q = clip.body_quat_w.astype(np.float64)
    res = np.zeros(3)
    for t in range(1, clip.num_frames - 1, 7):
        for b in range(len(clip.body_names)):
            mujoco.mju_subQuat(res, q[t + 1, b], q[t - 1, b])
            world = np.zeros(3)
            mujoco.mju_rotVecQuat(world, res / (2.0 * dt), q[t - 1, b])
            np.testing.assert_allclose(clip.body_ang_vel_w[t, b], world, atol=2e-3)
    # Smooth: starts and ends at rest, no velocity spikes.
    assert np.abs(clip.joint_vel[[0, -1]]).max() < 1e-4
    assert np.abs(clip.joint_vel).max() < 3.0
    assert np.abs(np.diff(clip.joint_vel, axis=0)).max() * clip.fps < 10.0


def test_tool_writes_valid_clip(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("make_stand_squat_clip", TOOL_PATH)
    assert spec is not None and spec.loader is not None
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    out = tmp_path / "short.npz"
    assert tool.main(["--out", str(out), "--duration", "4"]) == 0
    short = load_clip(out, expected_joint_names=g1.JOINT_NAMES)
    assert short.num_frames == 201


def _drop(key: str) -> Callable[[dict], None]:
    return lambda r: r.pop(key)


def _scale_quat(r: dict) -> None:
    r["root_quat"] = r["root_quat"].copy()
    r["root_quat"][5] *= 1.1


def _nan(r: dict) -> None:
    r["joint_vel"] = r["joint_vel"].copy()
    r["joint_vel"][3, 7] = np.nan


def _version(r: dict) -> None:
    meta = json.loads(str(r["metadata"]))
    r["metadata"] = np.asarray(json.dumps({**meta, "format_version": 2}))


def _one_frame(r: dict) -> None:
    for k, v in list(r.items()):
        if k.endswith(("_pos", "_vel", "_quat", "_pos_w", "_quat_w", "_vel_w")):
            r[k] = v[:1]


def _labels(r: dict) -> None:
    T, nb = r["joint_pos"].shape[0], r["contact_body_names"].shape[0]
    r["object_part_names"] = np.asarray(["seat"])
    r["contact_labels"] = np.full((T, nb, 1), 2, dtype=np.uint8)


def _swap_joints(r: dict) -> None:
    names = r["joint_names"].copy()
    names[[3, 4]] = names[[4, 3]]
    r["joint_names"] = names


MALFORMED = {
    "joint_columns": (
        lambda r: r.update(joint_pos=r["joint_pos"][:, :28]),
        "joint_pos has 28 columns, expected 29",
    ),
    "joint_names_count": (
        lambda r: r.update(joint_names=r["joint_names"][:28]),
        "joint_names lists 28 joints, expected 29",
    ),
    "joint_order": (
        _swap_joints,
        "joint_names[3] is 'left_ankle_pitch_joint', expected 'left_knee_joint'",
    ),
    "missing_key": (_drop("body_pos_w"), "missing key(s) body_pos_w"),
    "non_unit_quat": (_scale_quat, "root_quat is not a unit quaternion at index (5,)"),
    "nan": (_nan, "joint_vel has a non-finite value (NaN or inf) at index (3, 7)"),
    "version": (_version, "format_version 2 is not supported"),
    "fps": (lambda r: r.update(fps=np.asarray(0.0)), "fps is 0.0"),
    "one_frame": (_one_frame, "the clip has 1 frame(s), at least 2 are needed"),
    "labels": (_labels, "contact_labels must contain only 0 and 1"),
    "body_count": (
        lambda r: r.update(body_names=r["body_names"][:-1]),
        "body_pos_w has 30 bodies but body_names lists 29",
    ),
    "quat_shape": (
        lambda r: r.update(root_quat=r["root_quat"][:, :3]),
        "root_quat has shape (401, 3), expected (T, 4)",
    ),
}


def _assert_one_line(exc: pytest.ExceptionInfo[ClipFormatError], path: Path, text: str) -> None:
    msg = str(exc.value)
    assert "\n" not in msg and "\r" not in msg
    assert msg.startswith(f"clip {path}: ")
    assert text in msg
    assert "; " in msg  # problem; fix


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_clip_raises(case: str, raw: dict, tmp_path: Path) -> None:
    mutate, text = MALFORMED[case]
    mutate(raw)
    path = tmp_path / f"{case}.npz"
    np.savez(path, **raw)
    with pytest.raises(ClipFormatError) as exc:
        load_clip(path, expected_joint_names=g1.JOINT_NAMES)
    _assert_one_line(exc, path, text)


def test_wrong_file_type(tmp_path: Path) -> None:
    for path, write in (
        (tmp_path / "text.npz", lambda p: p.write_text("not a clip\nat all\n")),
        (tmp_path / "array.npy", lambda p: np.save(p, np.zeros(3))),
    ):
        write(path)
        with pytest.raises(ClipFormatError) as exc:
            load_clip(path)
        _assert_one_line(exc, path, "not an npz (zip) archive")


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.npz"
    for read in (load_clip, load_clip_metadata):
        with pytest.raises(ClipFormatError) as exc:
            read(path)
        _assert_one_line(exc, path, "file not found")


def test_save_refuses_invalid_clip(clip: MotionClip, tmp_path: Path) -> None:
    bad = MotionClip(**{**vars(clip), "joint_pos": clip.joint_pos[:, :28]})
    path = tmp_path / "bad.npz"
    with pytest.raises(ClipFormatError, match="joint_pos has 28 columns"):
        save_clip(bad, path)
    assert not path.exists()
