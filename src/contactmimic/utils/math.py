"""Batched rotation helpers on torch tensors. Quaternions are (w, x, y, z)."""

from __future__ import annotations

import torch

_HAMILTON: dict[tuple[torch.device, torch.dtype], torch.Tensor] = {}


def _hamilton_tensor(device: torch.device, dtype: torch.dtype) -> torch.Tensor:
    """H with (q1 * q2)_k = sum_ij q1_i q2_j H[i, j, k], flattened to (16, 4)."""
    key = (device, dtype)
    h = _HAMILTON.get(key)
    if h is None:
        table = torch.zeros(4, 4, 4, dtype=dtype)
        # w, x, y, z = 0, 1, 2, 3; entries (i, j, k, sign) of the Hamilton product
        for i, j, k, sgn in (
            (0, 0, 0, 1),
            (1, 1, 0, -1),
            (2, 2, 0, -1),
            (3, 3, 0, -1),
            (0, 1, 1, 1),
            (1, 0, 1, 1),
            (2, 3, 1, 1),
            (3, 2, 1, -1),
            (0, 2, 2, 1),
            (1, 3, 2, -1),
            (2, 0, 2, 1),
            (3, 1, 2, 1),
            (0, 3, 3, 1),
            (1, 2, 3, 1),
            (2, 1, 3, -1),
            (3, 0, 3, 1),
        ):
            table[i, j, k] = sgn
        h = _HAMILTON[key] = table.reshape(16, 4).to(device)
    return h


def quat_mul(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Hamilton product q1 * q2 (broadcasting over leading dims), as one outer product and
    one matrix product (few kernels: the env step calls this often)."""
    q1, q2 = torch.broadcast_tensors(q1, q2)
    outer = (q1.unsqueeze(-1) * q2.unsqueeze(-2)).flatten(-2)
    return outer @ _hamilton_tensor(q1.device, q1.dtype)


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """Conjugate (the inverse of a unit quaternion)."""
    return torch.cat((q[..., :1], -q[..., 1:]), dim=-1)


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v by unit quaternions q."""
    w = q[..., :1]
    xyz = q[..., 1:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)


def quat_apply_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v by the inverse of unit quaternions q."""
    return quat_apply(quat_conj(q), v)


def quat_from_euler_xyz(roll: torch.Tensor, pitch: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Quaternion of the intrinsic rotation yaw(z) * pitch(y) * roll(x)."""
    cr, sr = torch.cos(roll * 0.5), torch.sin(roll * 0.5)
    cp, sp = torch.cos(pitch * 0.5), torch.sin(pitch * 0.5)
    cy, sy = torch.cos(yaw * 0.5), torch.sin(yaw * 0.5)
    return torch.stack(
        (
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ),
        dim=-1,
    )


def yaw_quat(q: torch.Tensor) -> torch.Tensor:
    """The heading (rotation about world z) part of q."""
    w, x, y, z = q.unbind(-1)
    yaw = torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    zeros = torch.zeros_like(yaw)
    return quat_from_euler_xyz(zeros, zeros, yaw)


def quat_error_magnitude(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Rotation angle (rad, in [0, pi]) between two unit quaternions."""
    dq = quat_mul(quat_conj(q1), q2)
    return 2.0 * torch.atan2(dq[..., 1:].norm(dim=-1), dq[..., 0].abs())


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ),
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def matrix_first_two_columns(q: torch.Tensor) -> torch.Tensor:
    """The first two columns of the rotation matrix of q, flattened to 6 numbers."""
    m = quat_to_matrix(q)
    return m[..., :, :2].reshape(*q.shape[:-1], 6)


def subtract_frame(
    pos_a: torch.Tensor, quat_a: torch.Tensor, pos_b: torch.Tensor, quat_b: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pose of frame b expressed in frame a: (R_a^T (p_b - p_a), q_a^-1 q_b)."""
    return quat_apply_inverse(quat_a, pos_b - pos_a), quat_mul(quat_conj(quat_a), quat_b)
