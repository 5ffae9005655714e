"""Custom mink terms of the whole-body IK (``retarget.ik``).

``FramePoint`` resolves a ``FrameRef`` (a point fixed in a body, site or geom frame);
``PositionTask`` regulates that point's world position; ``ObstacleLimit`` keeps robot geoms
clear of obstacle geoms (witness and support-point rows, with push-out recovery) and
``FloorLimit`` keeps them above the floor plane (``docs/retarget.md``).
"""

from __future__ import annotations

from collections.abc import Sequence

import mink
import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.retarget.ik_config import FrameRef


class FramePoint:
    """A point fixed in a body, site or geom frame of a model (a resolved FrameRef)."""

    def __init__(self, model: mujoco.MjModel, frame: FrameRef) -> None:
        if len(frame) not in (2, 3):
            raise ContactMimicError(f"frame {frame!r} must be (type, name) or (type, name, offset)")
        ftype, fname = frame[0], frame[1]
        enum = mink.FRAME_TO_ENUM.get(ftype)
        if enum is None:
            raise ContactMimicError(f"frame type {ftype!r} unknown; use body, site or geom")
        self.id = mujoco.mj_name2id(model, enum, fname)
        if self.id < 0:
            raise ContactMimicError(
                f"the model has no {ftype} {fname!r}; fix RetargetCfg.keypoint_frames"
            )
        self.type, self.name = ftype, fname
        given = frame[2] if len(frame) == 3 else (0.0, 0.0, 0.0)
        offset = np.asarray(given, dtype=np.float64)
        if offset.shape != (3,):
            raise ContactMimicError(f"frame offset {given!r} must be 3 numbers (m)")
        self.offset = offset if np.any(offset) else None
        if ftype == "site":
            self.body = int(model.site_bodyid[self.id])
        elif ftype == "geom":
            self.body = int(model.geom_bodyid[self.id])
        else:
            self.body = int(self.id)
        self._pos = mink.FRAME_TO_POS_ATTR[ftype]
        self._mat = mink.FRAME_TO_XMAT_ATTR[ftype]

    def point(self, data: mujoco.MjData) -> np.ndarray:
        p = getattr(data, self._pos)[self.id]
        if self.offset is None:
            return p.copy()
        return p + getattr(data, self._mat)[self.id].reshape(3, 3) @ self.offset

    def xmat(self, data: mujoco.MjData) -> np.ndarray:
        return getattr(data, self._mat)[self.id].reshape(3, 3)


class PositionTask(mink.Task):
    """Regulate the world position of a point of a frame (3 rows, world axes)."""

    k: int = 3

    def __init__(
        self, model: mujoco.MjModel, frame: FrameRef, cost: float = 1.0, lm_damping: float = 0.0
    ) -> None:
        super().__init__(cost=np.full(3, float(cost)), gain=1.0, lm_damping=lm_damping)
        self.frame = FramePoint(model, frame)
        self.target = np.zeros(3)
        self.base_cost = float(cost)
        self._jac = np.zeros((3, model.nv))

    def set_cost(self, cost: float) -> None:
        self.cost[:] = cost

    def position(self, configuration: mink.Configuration) -> np.ndarray:
        return self.frame.point(configuration.data)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return self.position(configuration) - self.target

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        m, d = configuration.model, configuration.data
        mujoco.mj_jac(m, d, self._jac, None, self.position(configuration), self.frame.body)
        return self._jac.copy()


class ObstacleLimit(mink.Limit):
    """Keep (robot geom, obstacle geom) pairs at least ``min_distance`` apart.

    Per pair closer than ``detection_distance`` (bounding spheres cull the rest first),
    ``mj_geomDistance`` gives the signed distance d, the witness points p1 (robot) and p2
    (obstacle) and the normal n from robot toward obstacle. Like
    ``mink.CollisionAvoidanceLimit``, the separation rate along n is bounded,
    -n^T (J(p2) - J(p1)) dq <= gain * (d - min_distance), with two changes:

    * recovery: a pair closer than ``min_distance`` (or penetrating) must separate by
      gain * (min_distance - d), at most ``max_recovery`` per step (so that a deep start
      stays feasible within the step bounds); mink only forbids approaching further;
    * support points: one witness point lets a flat robot geom rock on a face (the other
      corners swing in). Every support point s (box corners; capsule ends with the radius)
      in front of the obstacle's tangent plane (p2, n) also gets a row with its plane
      distance n^T (p2 - s) - r. Points already behind the plane (wrapped around an
      edge) are left to the witness row.

    Bounds are on the step dq itself (position level, independent of dt)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        pairs: Sequence[tuple[int, int]],
        min_distance: float = 0.008,
        detection_distance: float = 0.1,
        gain: float = 0.85,
        support_points: bool = True,
        max_recovery: float = 0.02,
    ) -> None:
        self.model = model
        self.max_recovery = max_recovery
        self.pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        self.min_distance = min_distance
        self.detection_distance = detection_distance
        self.gain = gain
        self._rsum = model.geom_rbound[self.pairs[:, 0]] + model.geom_rbound[self.pairs[:, 1]]
        self._bounded = (model.geom_rbound[self.pairs] > 0).all(axis=1)
        self._support: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        if support_points:
            for g in set(self.pairs[:, 0].tolist()):
                pts, r = _support_points(model, g)
                if len(pts) > 1:
                    self._support[g] = (np.array(pts), np.full(len(pts), r))
        self._fromto = np.zeros(6)
        self._jac1 = np.zeros((3, model.nv))
        self._jac2 = np.zeros((3, model.nv))

    def candidates(self, data: mujoco.MjData, reach: float) -> np.ndarray:
        """Pairs whose bounding spheres are closer than ``reach``."""
        if not len(self.pairs):
            return np.zeros(0, dtype=np.int64)
        gap = np.linalg.norm(
            data.geom_xpos[self.pairs[:, 0]] - data.geom_xpos[self.pairs[:, 1]], axis=1
        )
        return np.flatnonzero(~self._bounded | (gap - self._rsum < reach))

    def min_distance_of(self, data: mujoco.MjData, distmax: float) -> float:
        """Smallest signed distance over the pairs (``distmax`` if all are farther)."""
        best = distmax
        for i in self.candidates(data, distmax):
            g1, g2 = self.pairs[i]
            best = min(best, mujoco.mj_geomDistance(self.model, data, g1, g2, distmax, None))
        return float(best)

    def _row(
        self, d: mujoco.MjData, n: np.ndarray, p1: np.ndarray, g1: int, p2: np.ndarray, g2: int
    ) -> np.ndarray:
        m = self.model
        mujoco.mj_jac(m, d, self._jac1, None, p1, m.geom_bodyid[g1])
        mujoco.mj_jac(m, d, self._jac2, None, p2, m.geom_bodyid[g2])
        return -n @ (self._jac2 - self._jac1)

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        del dt  # position-level bound on dq
        m, d = self.model, configuration.data
        ft, distmax = self._fromto, self.detection_distance
        G, h = [], []
        for i in self.candidates(d, distmax):
            g1, g2 = (int(g) for g in self.pairs[i])
            dist = mujoco.mj_geomDistance(m, d, g1, g2, distmax, ft)
            if dist >= distmax:
                continue
            p1, p2 = ft[:3].copy(), ft[3:].copy()
            normal = p2 - p1
            norm = np.linalg.norm(normal)
            if norm < 1e-9:  # touching exactly: no normal; the next step resolves it
                continue
            normal *= (1.0 if dist >= 0.0 else -1.0) / norm  # from robot toward obstacle
            G.append(self._row(d, normal, p1, g1, p2, g2))
            h.append(max(self.gain * (dist - self.min_distance), -self.max_recovery))
            if g1 not in self._support:
                continue
            local, radius = self._support[g1]
            pts = d.geom_xpos[g1] + local @ d.geom_xmat[g1].reshape(3, 3).T
            plane = (p2 - pts) @ normal - radius
            for j in np.flatnonzero((plane >= 0.0) & (plane < distmax)):
                G.append(self._row(d, normal, pts[j] + radius[j] * normal, g1, p2, g2))
                h.append(max(self.gain * (plane[j] - self.min_distance), -self.max_recovery))
        if not G:
            return mink.Constraint()
        return mink.Constraint(G=np.array(G), h=np.array(h))


class FloorLimit(mink.Limit):
    """Keep collision geoms above the floor plane z = height (+ clearance).

    Each geom is reduced to support points (box and mesh: the corners of its box; capsule:
    the two segment ends with the radius; sphere: the centre with the radius; cylinder:
    points on both rims). A support point p closer than ``detection_distance`` gives the
    linearised row  -J_z(p) dq <= max(gain * (z(p) - r - height - clearance),
    -max_recovery) + relaxation (a point below the floor is lifted, at most max_recovery
    per step)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        geom_ids: Sequence[int],
        height: float = 0.0,
        clearance: float = 0.0,
        detection_distance: float = 0.1,
        gain: float = 0.85,
        relaxation: float = 0.0,
        max_recovery: float = 0.02,
    ) -> None:
        self.model = model
        self.relaxation = relaxation
        self.max_recovery = max_recovery
        self.exclude: set[int] = set()
        """Geom ids left out (e.g. the geoms of a pinned foot, whose height the pin fixes)."""
        self.height = height
        self.clearance = clearance
        self.detection_distance = detection_distance
        self.gain = gain
        geoms, local, radius = [], [], []
        for g in geom_ids:
            pts, r = _support_points(model, int(g))
            geoms += [int(g)] * len(pts)
            local += list(pts)
            radius += [r] * len(pts)
        self.geom = np.array(geoms, dtype=np.int64)
        self.local = np.array(local, dtype=np.float64).reshape(-1, 3)
        self.radius = np.array(radius, dtype=np.float64)
        self.body = model.geom_bodyid[self.geom] if len(self.geom) else np.zeros(0, np.int64)
        self._jacp = np.zeros((3, model.nv))

    def heights(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """World support points (n, 3) and their lowest z above the floor (n,)."""
        if not len(self.geom):
            return np.zeros((0, 3)), np.zeros(0)
        xmat = data.geom_xmat[self.geom].reshape(-1, 3, 3)
        pts = data.geom_xpos[self.geom] + np.einsum("nij,nj->ni", xmat, self.local)
        return pts, pts[:, 2] - self.radius - self.height

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        del dt  # position-level bound on dq, like ConfigurationLimit
        pts, z = self.heights(configuration.data)
        near = z < self.detection_distance
        if self.exclude:
            near &= ~np.isin(self.geom, list(self.exclude))
        active = np.flatnonzero(near)
        if not len(active):
            return mink.Constraint()
        G = np.zeros((len(active), self.model.nv))
        for row, i in enumerate(active):
            mujoco.mj_jac(
                self.model, configuration.data, self._jacp, None, pts[i], int(self.body[i])
            )
            G[row] = -self._jacp[2]
        h = np.maximum(self.gain * (z[active] - self.clearance), -self.max_recovery)
        h += self.relaxation
        return mink.Constraint(G=G, h=h)


def _support_points(model: mujoco.MjModel, g: int) -> tuple[list[np.ndarray], float]:
    t, s = model.geom_type[g], model.geom_size[g]
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return [np.zeros(3)], float(s[0])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return [np.array([0.0, 0.0, -s[1]]), np.array([0.0, 0.0, s[1]])], float(s[0])
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        ang = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
        rim = [
            np.array([s[0] * np.cos(a), s[0] * np.sin(a), z]) for a in ang for z in (-s[1], s[1])
        ]
        return rim, 0.0
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return list(signs * s[:3]), 0.0
    # ellipsoid, mesh, others: the corners of the local bounding box (conservative)
    centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    return list(centre + signs * half), 0.0
