"""The batched rotation helpers against MuJoCo's own quaternion routines."""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from contactmimic.utils.math import (
    quat_apply,
    quat_apply_inverse,
    quat_conj,
    quat_from_euler_xyz,
    quat_mul,
    quat_to_matrix,
    yaw_quat,
)


def _unit_quats(n: int, seed: int = 0) -> torch.Tensor:
    q = torch.randn(n, 4, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    return q / q.norm(dim=-1, keepdim=True)


def test_matrix_product_and_conjugate_match_mujoco() -> None:
    q1, q2 = _unit_quats(32, 1), _unit_quats(32, 2)
    mats = quat_to_matrix(q1).numpy()
    prods = quat_mul(q1, q2).numpy()
    for i in range(32):
        ref = np.zeros(9)
        mujoco.mju_quat2Mat(ref, q1[i].numpy())
        np.testing.assert_allclose(mats[i].ravel(), ref, atol=1e-12)
        ref_q = np.zeros(4)
        mujoco.mju_mulQuat(ref_q, q1[i].numpy(), q2[i].numpy())
        np.testing.assert_allclose(prods[i], ref_q, atol=1e-12)
        neg = np.zeros(4)
        mujoco.mju_negQuat(neg, q1[i].numpy())
        np.testing.assert_allclose(quat_conj(q1[i]).numpy(), neg, atol=0)
    assert quat_to_matrix(q1[0]).shape == (3, 3)
    assert quat_to_matrix(q1.view(4, 8, 4)).shape == (4, 8, 3, 3)


def test_rotations_of_vectors_match_matrices() -> None:
    q = _unit_quats(16, 3)
    v = torch.randn(16, 3, dtype=torch.float64)
    rotated = quat_apply(q, v)
    torch.testing.assert_close(rotated, (quat_to_matrix(q) @ v[..., None])[..., 0])
    torch.testing.assert_close(quat_apply_inverse(q, rotated), v)


def test_yaw_quat_keeps_the_heading_only() -> None:
    yaw = torch.linspace(-3.0, 3.0, 13, dtype=torch.float64)
    roll, pitch = 0.3 * torch.ones_like(yaw), -0.2 * torch.ones_like(yaw)
    q = quat_from_euler_xyz(roll, pitch, yaw)
    heading = yaw_quat(q)
    zeros = torch.zeros_like(yaw)
    torch.testing.assert_close(heading, quat_from_euler_xyz(zeros, zeros, yaw))
    # the heading of a heading is itself, and it has no x / y components
    torch.testing.assert_close(yaw_quat(heading), heading)
    assert torch.all(heading[:, 1:3] == 0)


def test_rotations_broadcast_over_bodies() -> None:
    q = _unit_quats(6, 4).view(6, 1, 4)
    v = torch.randn(6, 5, 3, dtype=torch.float64)
    out = quat_apply(q, v)
    assert out.shape == (6, 5, 3)
    torch.testing.assert_close(out[:, 2], quat_apply(q[:, 0], v[:, 2]))
    torch.testing.assert_close(quat_apply_inverse(q.expand(6, 5, 4), out), v)


def test_euler_quaternion_matches_mujoco() -> None:
    rpy = torch.tensor([[0.3, -0.2, 1.1], [-1.0, 0.5, -2.5], [0.0, 0.0, 0.0]], dtype=torch.float64)
    q = quat_from_euler_xyz(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    for i in range(3):
        ref = np.zeros(4)
        mujoco.mju_euler2Quat(ref, rpy[i].numpy(), "XYZ")  # intrinsic x, then y, then z
        np.testing.assert_allclose(q[i].numpy(), ref, atol=1e-12)
