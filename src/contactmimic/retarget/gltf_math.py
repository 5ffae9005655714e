"""Transforms and quaternions of glTF data, and the glTF -> robot world conversion.

glTF quaternions are (x, y, z, w), the robot's (w, x, y, z). glTF is Y-up with a character
facing +Z (its left +X); the robot world is Z-up, +X forward, +Y left: ``YUP_TO_ZUP`` takes
glTF +Z to +X, +X to +Y and +Y to +Z, ``(x, y, z)_zup = s * (z, x, y)_gltf`` with the unit
scale s (``docs/humoto.md``).
"""

from __future__ import annotations

import numpy as np

from contactmimic.errors import ClipFormatError

# glTF (Y-up, +Z forward, +X left) -> robot world (Z-up, +X forward, +Y left); det = +1.
YUP_TO_ZUP: np.ndarray = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
UNIT_SCALE: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNITS: tuple[str, ...] = (*UNIT_SCALE, "auto")


# ---------------------------------------------------------------------------------------------
# Transforms and quaternions
# ---------------------------------------------------------------------------------------------
def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) glTF quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)), -1),
            np.stack((2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)), -1),
            np.stack((2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)), -1),
        ),
        axis=-2,
    )


def matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (w, x, y, z), w >= 0."""
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    cand = np.stack(
        (
            np.stack((1 + m00 + m11 + m22, R[..., 2, 1] - R[..., 1, 2],
                      R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]), -1),
            np.stack((R[..., 2, 1] - R[..., 1, 2], 1 + m00 - m11 - m22,
                      R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]), -1),
            np.stack((R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0],
                      1 - m00 + m11 - m22, R[..., 1, 2] + R[..., 2, 1]), -1),
            np.stack((R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0],
                      R[..., 1, 2] + R[..., 2, 1], 1 - m00 - m11 + m22), -1),
        ),
        axis=-2,
    )  # fmt: skip
    best = np.argmax(np.stack((m00 + m11 + m22, m00, m11, m22), -1), axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def trs_matrix(t: np.ndarray, q_xyzw: np.ndarray, s: np.ndarray) -> np.ndarray:
    """T @ R @ S as (..., 4, 4) from (..., 3), (..., 4) xyzw and (..., 3)."""
    t, q, s = np.asarray(t, float), np.asarray(q_xyzw, float), np.asarray(s, float)
    shape = np.broadcast_shapes(t.shape[:-1], q.shape[:-1], s.shape[:-1])
    out = np.zeros((*shape, 4, 4))
    out[..., :3, :3] = quat_xyzw_to_matrix(q) * s[..., None, :]
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def polar_rotation(M: np.ndarray) -> np.ndarray:
    """Nearest rotation (..., 3, 3) to each linear part M = R @ S (S symmetric)."""
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, -1] *= d[..., None]
    return U @ Vt


def decompose_matrix(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(4, 4) -> translation, quaternion xyzw, scale (assumes no shear)."""
    lin = M[:3, :3]
    s = np.linalg.norm(lin, axis=0)
    if np.linalg.det(lin) < 0:
        s[0] = -s[0]
    w, x, y, z = matrix_to_quat_wxyz(lin / s)
    return M[:3, 3].copy(), np.array([x, y, z, w]), s


def slerp(q0: np.ndarray, q1: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Shortest-path spherical interpolation of (..., 4) quaternions (any component order)."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    alpha = np.asarray(alpha, float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    near = sin < 1e-6
    safe = np.where(near, 1.0, sin)
    w0 = np.where(near, 1.0 - alpha, np.sin((1.0 - alpha) * theta) / safe)
    w1 = np.where(near, alpha, np.sin(alpha * theta) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def to_zup_points(p: np.ndarray, unit: str = "cm") -> np.ndarray:
    """(..., 3) glTF points in ``unit`` -> robot world (Z-up, metres): s * (z, x, y)."""
    return UNIT_SCALE[_unit(unit)] * (np.asarray(p, float) @ YUP_TO_ZUP.T)


def to_zup_rotations(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) glTF rotations -> the same rotations in the robot world frame."""
    return YUP_TO_ZUP @ R @ YUP_TO_ZUP.T


def _unit(unit: str) -> str:
    if unit not in UNIT_SCALE:
        raise ClipFormatError(f"unit {unit!r} is not one of {tuple(UNIT_SCALE)}; pass cm, m or mm")
    return unit
