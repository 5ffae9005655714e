"""Static plausibility of a retargeted clip: the centre of mass over the support (the soles
on the floor, plus the bodies resting on the object) in every frame."""

from __future__ import annotations

import mujoco
import numpy as np

from contactmimic.robots.g1 import constants as g1


def support_check(
    m: mujoco.MjModel, qpos: np.ndarray, labels: np.ndarray, margin: float = 0.01
) -> dict[str, float]:
    """Static plausibility: the centre of mass over the support (soles on the floor, plus
    the bodies resting on the object). Returns the fraction of frames supported and the
    largest distance of the CoM outside the support polygon."""
    d = mujoco.MjData(m)
    soles = [m.geom(f"{s}_foot_collision").id for s in ("left", "right")]
    contact_ids = [m.body(b).id for b in g1.CONTACT_BODIES]
    root = m.body(g1.ROOT_BODY).id
    outside = []
    for t in range(qpos.shape[0]):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        pts = []
        for g in soles:  # a sole whose lowest corner is on the floor supports with its area
            rot = d.geom_xmat[g].reshape(3, 3)
            corners = [
                d.geom_xpos[g] + rot @ (m.geom_size[g] * np.array([sx, sy, -1.0]))
                for sx in (-1, 1)
                for sy in (-1, 1)
            ]
            if min(c[2] for c in corners) < 0.015:
                pts += [c[:2] for c in corners]
        for b, bid in enumerate(contact_ids):
            if labels[t, b].any():
                pts.append(d.xpos[bid][:2])
        outside.append(_distance_outside(d.subtree_com[root][:2], np.array(pts)))
    out = np.array(outside)
    return {
        "supported_fraction": float(np.mean(out <= margin)),
        "max_com_outside_m": float(out.max()),
    }


def _distance_outside(p: np.ndarray, pts: np.ndarray) -> float:
    """Distance of p outside the convex hull of pts (0 inside); inf without support."""
    if len(pts) == 0:
        return float("inf")
    hull = _hull(pts)
    if len(hull) < 3:
        return float(np.min(np.linalg.norm(pts - p, axis=1)))
    inside = all(
        np.cross(b - a, p - a) >= 0 for a, b in zip(hull, np.roll(hull, -1, 0), strict=True)
    )
    if inside:
        return 0.0
    best = np.inf
    for a, b in zip(hull, np.roll(hull, -1, 0), strict=True):
        u = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(a + u * (b - a) - p)))
    return best


def _hull(pts: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (monotone chain)."""
    pts = np.unique(np.round(pts, 6), axis=0)
    if len(pts) < 3:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(points: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for q in points:
            while len(out) >= 2 and np.cross(out[-1] - out[-2], q - out[-2]) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])
