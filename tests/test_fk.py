"""Batched forward kinematics on torch (pytorch-kinematics) against C MuJoCo's."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import load_clip
from contactmimic.motion.fk import clip_frame_qpos
from contactmimic.motion.torch_fk import RobotFK
from contactmimic.robots.g1 import constants as g1

CLIP = Path(__file__).resolve().parents[1] / "data" / "humoto_clips" / "sit_and_squat.npz"


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))


def _clip_qpos(model: mujoco.MjModel, stride: int) -> np.ndarray:
    clip = load_clip(CLIP, expected_joint_names=g1.JOINT_NAMES)
    frames = range(0, clip.num_frames, stride)
    return np.stack([clip_frame_qpos(model, clip, t, model.qpos0.copy()) for t in frames])


def _mujoco_poses(model: mujoco.MjModel, qpos: np.ndarray, ids: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    data = mujoco.MjData(model)
    pos, quat = [], []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pos.append(data.xpos[ids].copy())
        quat.append(data.xquat[ids].copy())
    return np.stack(pos), np.stack(quat)


def test_body_poses_match_mujoco_on_a_shipped_clip(model: mujoco.MjModel) -> None:
    qpos = _clip_qpos(model, stride=5)
    fk = RobotFK(model, g1.ROOT_BODY)
    assert fk.body_names[0] == "pelvis" and len(fk.body_names) == model.nbody - 1
    assert set(fk.joint_names) == set(g1.JOINT_NAMES)
    pos, quat = fk.body_poses_from_qpos(qpos)
    ref_pos, ref_quat = _mujoco_poses(model, qpos, fk.body_ids)
    assert pos.shape == ref_pos.shape == (len(qpos), model.nbody - 1, 3)
    np.testing.assert_allclose(pos, ref_pos, atol=1e-5, rtol=0)
    # q and -q are one rotation; MuJoCo keeps whichever sign its products give
    same_sign = np.where(np.sum(quat * ref_quat, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(quat, ref_quat * same_sign, atol=1e-5, rtol=0)
    assert np.all(quat[..., 0] >= 0.0)
    # the clip moves: the check covers more than one configuration
    assert np.ptp(ref_pos[:, list(fk.body_names).index("torso_link"), 2]) > 0.1


def test_a_joint_moves_only_the_bodies_below_it(model: mujoco.MjModel) -> None:
    fk = RobotFK(model, g1.ROOT_BODY)
    base = torch.zeros(1, len(fk.joint_names), dtype=torch.float64)
    bent = base.clone()
    bent[0, fk.joint_names.index("left_knee_joint")] = 1.0
    root_pos = torch.tensor([[0.0, 0.0, 0.8]], dtype=torch.float64)
    root_quat = torch.tensor([[1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    p0, _ = fk.body_poses(root_pos, root_quat, base)
    p1, _ = fk.body_poses(root_pos, root_quat, bent)
    moved = {n for n, d in zip(fk.body_names, (p1 - p0).norm(dim=-1)[0], strict=True)
             if d > 1e-9}
    assert moved == {"left_ankle_pitch_link", "left_ankle_roll_link"}


def test_wrong_qpos_shape_is_one_clear_error(model: mujoco.MjModel) -> None:
    with pytest.raises(ContactMimicError, match=r"expected \(T, nq=36\)"):
        RobotFK(model, g1.ROOT_BODY).body_poses_from_qpos(np.zeros((3, 35)))
