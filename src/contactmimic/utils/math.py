"""Batched rotation helpers on torch tensors. Quaternions are (w, x, y, z)."""

from __future__ import annotations

from collections.abc import Callable

import torch

_CONSTANTS: dict[tuple[str, torch.device, torch.dtype], torch.Tensor] = {}


def _constant(
    name: str, build: list | Callable[[], torch.Tensor], device: torch.device, dtype: torch.dtype
) -> torch.Tensor:
    """A constant table on ``device`` in ``dtype``, built once per (name, device, dtype)
    from a nested list or a function returning a CPU tensor."""
    key = (name, device, dtype)
    t = _CONSTANTS.get(key)
    if t is None:
        value = build() if callable(build) else torch.tensor(build)
        t = _CONSTANTS[key] = value.to(device=device, dtype=dtype)
    return t


def _hamilton_table() -> torch.Tensor:
    """H with (q1 * q2)_k = sum_ij q1_i q2_j H[i, j, k], flattened to (16, 4)."""
    table = torch.zeros(4, 4, 4, dtype=torch.float64)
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
    return table.reshape(16, 4)


def _rotation_table() -> torch.Tensor:
    """M with R(q).flatten() = I.flatten() + (q outer q).flatten() @ M for unit q."""
    table = torch.zeros(4, 4, 9, dtype=torch.float64)
    w, x, y, z = 0, 1, 2, 3
    # R = I + 2 * (quadratic terms); each entry's terms as (i, j, coefficient)
    for k, terms in enumerate((
        ((y, y, -2), (z, z, -2)), ((x, y, 2), (w, z, -2)), ((x, z, 2), (w, y, 2)),
        ((x, y, 2), (w, z, 2)), ((x, x, -2), (z, z, -2)), ((y, z, 2), (w, x, -2)),
        ((x, z, 2), (w, y, -2)), ((y, z, 2), (w, x, 2)), ((x, x, -2), (y, y, -2)),
    )):
        for i, j, coef in terms:
            table[i, j, k] += coef
    return table.reshape(16, 9)


def quat_mul(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Hamilton product q1 * q2 (broadcasting over leading dims), as one outer product and
    one matrix product (few kernels: the env step calls this often)."""
    q1, q2 = torch.broadcast_tensors(q1, q2)
    outer = (q1.unsqueeze(-1) * q2.unsqueeze(-2)).flatten(-2)
    return outer @ _constant("hamilton", _hamilton_table, q1.device, q1.dtype)


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """Conjugate (the inverse of a unit quaternion), as one multiply."""
    return q * _constant("conj", [1.0, -1.0, -1.0, -1.0], q.device, q.dtype)


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v by unit quaternions q (through the rotation matrix: fewer kernels
    than the cross-product form)."""
    return (quat_to_matrix(q) @ v.unsqueeze(-1)).squeeze(-1)


def quat_apply_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v by the inverse of unit quaternions q (R^T v)."""
    return matrix_apply_inverse(quat_to_matrix(q), v)


def matrix_apply_inverse(m: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v by the transposes of rotation matrices m (``quat_apply_inverse``
    of a matrix already built: the same operations)."""
    return (v.unsqueeze(-2) @ m).squeeze(-2)


def quat_from_euler_xyz(roll: torch.Tensor, pitch: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Quaternion of the intrinsic rotation yaw(z) * pitch(y) * roll(x)."""
    half = 0.5 * torch.stack((roll, pitch, yaw), dim=-1)
    cs = torch.stack((half.cos(), half.sin()), dim=-1)  # (..., axis, [cos, sin])
    # per axis: (cos, sin) -> (w, x, y, z) of the rotation about that axis
    axis_quats = cs.unsqueeze(-2) @ _constant(
        "axes",
        [[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]],
         [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
         [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]],
        roll.device, roll.dtype,
    )
    qx, qy, qz = axis_quats.squeeze(-2).unbind(-2)
    return quat_mul(quat_mul(qz, qy), qx)


def yaw_quat(q: torch.Tensor) -> torch.Tensor:
    """The heading (rotation about world z) part of q."""
    w, x, y, z = q.unbind(-1)
    half = 0.5 * torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    # (cos(yaw/2), 0, 0, sin(yaw/2)) without building the three Euler factors
    cs = torch.stack((half.cos(), half.sin()), dim=-1)
    return cs @ _constant("yaw", [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]], q.device, q.dtype)


def quat_error_magnitude(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Rotation angle (rad, in [0, pi]) between two unit quaternions."""
    dq = quat_mul(quat_conj(q1), q2)
    return 2.0 * torch.atan2(dq[..., 1:].norm(dim=-1), dq[..., 0].abs())


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions (one outer product, one matrix
    product: few kernels)."""
    m = _constant("rotation", _rotation_table, q.device, q.dtype)
    c = _constant("identity", lambda: torch.eye(3).flatten(), q.device, q.dtype)
    outer = (q.unsqueeze(-1) * q.unsqueeze(-2)).flatten(-2)
    return torch.addmm(c, outer.reshape(-1, 16), m).reshape(*q.shape[:-1], 3, 3)


def matrix_first_two_columns(q: torch.Tensor) -> torch.Tensor:
    """The first two columns of the rotation matrix of q, flattened to 6 numbers."""
    m = quat_to_matrix(q)
    return m[..., :, :2].reshape(*q.shape[:-1], 6)


def subtract_frame(
    pos_a: torch.Tensor, quat_a: torch.Tensor, pos_b: torch.Tensor, quat_b: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pose of frame b expressed in frame a: (R_a^T (p_b - p_a), q_a^-1 q_b)."""
    return quat_apply_inverse(quat_a, pos_b - pos_a), quat_mul(quat_conj(quat_a), quat_b)
