"""Whole-body inverse kinematics over time: keypoint trajectories -> G1 configurations.

One differential-IK problem per frame, solved with mink (tasks and limits on C MuJoCo) and
the dense QP solver DAQP: keypoint position (and optional orientation) tasks, a posture
regulariser, smoothness toward the previous frame's solution, joint limits, collision
avoidance against obstacle geoms, a floor limit and foot planting. ``docs/retarget.md``
describes the formulation; ``qpos_to_clip`` turns the result into a clip (format v1).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import mink
import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip, default_metadata
from contactmimic.motion.fk import (
    body_poses,
    clip_from_poses,
    joint_qpos_adr,
    robot_body_ids,
)
from contactmimic.robots.g1 import constants as g1

FrameRef = tuple[str, str] | tuple[str, str, tuple[float, float, float]]
"""(frame type, frame name[, offset]): type "body" (origin), "site" or "geom" (centre); the
optional offset (m) is a point fixed in that frame (e.g. the toe on the foot body)."""

DEFAULT_KEYPOINT_FRAMES: dict[str, FrameRef] = {
    "pelvis": ("body", "pelvis"),
    "torso": ("body", "torso_link", (0.0, 0.0, 0.2)),  # chest: the origin is at the waist
    "head": ("geom", "head_collision"),
    **{
        f"{s}_{kp}": frame
        for s in ("left", "right")
        for kp, frame in (
            ("hip", ("body", f"{s}_hip_roll_link")),
            ("knee", ("body", f"{s}_knee_link")),
            ("ankle", ("body", f"{s}_ankle_roll_link")),
            ("foot", ("site", f"{s}_foot")),
            ("toe", ("body", f"{s}_ankle_roll_link", (0.11, 0.0, -0.025))),
            ("shoulder", ("body", f"{s}_shoulder_roll_link")),
            ("elbow", ("body", f"{s}_elbow_link")),
            ("wrist", ("body", f"{s}_wrist_yaw_link")),
            ("hand", ("site", f"{s}_palm")),
        )
    },
}
"""Keypoint name -> robot frame. Only the keypoints a track lists are used."""

DEFAULT_POSITION_COSTS: dict[str, float] = {
    "pelvis": 10.0,
    "torso": 5.0,
    "head": 2.0,
    **{
        f"{s}_{kp}": c
        for s in ("left", "right")
        for kp, c in (
            ("hip", 5.0),
            ("knee", 5.0),
            ("ankle", 10.0),
            ("foot", 10.0),
            ("toe", 5.0),
            ("shoulder", 3.0),
            ("elbow", 5.0),
            ("wrist", 10.0),
            ("hand", 10.0),
        )
    },
}
"""Per-keypoint position cost (per metre of error; the QP weighs cost^2 * error^2)."""

DEFAULT_FEET: dict[str, tuple[str, tuple[str, ...]]] = {
    "left": ("left_ankle_roll_link", ("left_foot", "left_ankle", "left_toe")),
    "right": ("right_ankle_roll_link", ("right_foot", "right_ankle", "right_toe")),
}
"""Foot -> (robot foot body that is pinned, keypoints that track that foot, first found)."""


@dataclass
class KeypointTrack:
    """Keypoint trajectories to retarget (world frame, Z up, metres).

    ``orientations`` maps some keypoint names to (T, 4) wxyz world orientations of their
    robot frames (e.g. pelvis and torso heading); ``weights`` (T, K) scales every cost of
    keypoint k in frame t (0 = ignore it in that frame, e.g. occluded or unreliable)."""

    fps: float
    names: tuple[str, ...]
    positions: np.ndarray  # (T, K, 3)
    orientations: Mapping[str, np.ndarray] = field(default_factory=dict)  # name -> (T, 4)
    weights: np.ndarray | None = None  # (T, K), >= 0

    def __post_init__(self) -> None:
        self.names = tuple(self.names)
        self.positions = np.asarray(self.positions, dtype=np.float64)
        p = self.positions
        K = len(self.names)
        if len(set(self.names)) != K:
            raise ContactMimicError(f"keypoint names must be unique, got {self.names}")
        if p.ndim != 3 or p.shape[1:] != (K, 3) or p.shape[0] < 1:
            raise ContactMimicError(
                f"keypoint positions have shape {p.shape}, expected (T, {K}, 3) with T >= 1 "
                "(one row per name in names)"
            )
        if not np.all(np.isfinite(p)):
            raise ContactMimicError(
                "keypoint positions contain NaN or inf; give such keypoints weight 0 and any "
                "finite position instead"
            )
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise ContactMimicError(f"keypoint track fps is {self.fps}; it must be > 0")
        T = p.shape[0]
        ori = {}
        for name, q in dict(self.orientations).items():
            if name not in self.names:
                raise ContactMimicError(
                    f"orientation given for {name!r}, which is not a keypoint of the track"
                )
            q = np.asarray(q, dtype=np.float64)
            if q.shape != (T, 4) or not np.all(np.isfinite(q)):
                raise ContactMimicError(
                    f"orientation of {name!r} has shape {q.shape} (or non-finite values), "
                    f"expected finite (T, 4) = ({T}, 4) wxyz quaternions"
                )
            n = np.linalg.norm(q, axis=-1, keepdims=True)
            if np.any(n < 1e-9):
                raise ContactMimicError(f"orientation of {name!r} contains a zero quaternion")
            ori[name] = q / n
        self.orientations = ori
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=np.float64)
            if w.shape != (T, K) or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ContactMimicError(
                    f"keypoint weights have shape {w.shape} (or negative/non-finite values), "
                    f"expected finite (T, K) = ({T}, {K}) values >= 0"
                )
            self.weights = w

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    def weight(self, t: int, k: int) -> float:
        return 1.0 if self.weights is None else float(self.weights[t, k])


@dataclass
class RetargetCfg:
    """Costs, limits and solver settings of the per-frame IK (docs/retarget.md)."""

    keypoint_frames: dict[str, FrameRef] = field(
        default_factory=lambda: dict(DEFAULT_KEYPOINT_FRAMES)
    )
    position_costs: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_POSITION_COSTS))
    default_position_cost: float = 5.0
    """Position cost of keypoints missing from ``position_costs``."""
    orientation_costs: dict[str, float | tuple[float, float, float]] = field(
        default_factory=lambda: {"pelvis": 2.0, "torso": 2.0}
    )
    """Orientation cost (per rad), used for keypoints the track gives an orientation for;
    a 3-tuple weighs the frame's local axes (e.g. (0, 0, c) ~ heading only for the pelvis)."""
    default_orientation_cost: float = 1.0
    posture_cost: float = 0.02
    """Pull (per rad) of every robot joint toward ``posture_joint_pos`` (regulariser)."""
    posture_joint_pos: tuple[float, ...] | None = None
    """Nominal joint angles in robots/g1 JOINT_NAMES order; None = the G1 default pose."""
    smoothness_cost: float = 0.2
    """Pull (per rad) of every joint toward the previous frame's solution."""
    root_smoothness_cost: tuple[float, float] = (0.5, 0.2)
    """(position per m, orientation per rad) pull of the root toward its previous pose."""
    damping: float = 1e-3
    """Levenberg-Marquardt damping of each QP step (all DoFs, root included)."""
    keypoint_lm_damping: float = 0.1
    """Error-scaled LM damping of the keypoint tasks (mink's lm_damping): large residuals
    (unreachable targets) damp the step, small ones don't slow convergence."""
    dt: float = 1.0
    """mink's integration step. The QP variable is the configuration step dq = v * dt;
    every bound here is on dq (per iteration) whatever dt is; only the "mink" collision
    limit divides its bound by dt, so leave dt at 1 with it."""
    solver: str = "daqp"
    max_iters: int = 20
    """QP iterations per frame (warm-started from the previous frame)."""
    first_frame_iters: int = 200
    tol: float = 1e-4
    """A frame is converged when the largest |dq| component of a step is below tol."""
    max_joint_step: float | None = 0.2
    """Trust region: largest joint change per QP iteration (rad), None = unbounded."""
    max_root_step: tuple[float, float] | None = (0.1, 0.2)
    """Trust region of the root per iteration: (translation m, rotation rad)."""
    joint_limits: bool = True
    joint_limit_gain: float = 0.95
    collision_avoidance: bool = True
    collision_limit: str = "support"
    """"support": ObstacleLimit (witness + support-point rows, push-out recovery);
    "mink": mink.CollisionAvoidanceLimit (one witness row per pair, no recovery)."""
    collision_min_distance: float = 0.008
    collision_detection_distance: float = 0.1
    collision_gain: float = 0.85
    max_recovery: float = 0.02
    """Largest push-out (m per QP step) demanded of a penetrating pair or floor point."""
    floor_limit: bool = True
    floor_height: float = 0.0
    floor_min_clearance: float = 0.0
    floor_detection_distance: float = 0.1
    floor_gain: float = 0.85
    floor_relaxation: float = 1e-5
    """Added to each floor bound (m) so rows at contact stay feasible with a pinned foot."""
    foot_planting: bool = True
    plant_speed: float = 0.01
    """A foot is planted while its keypoint moves less than this (m per frame) ..."""
    plant_height: float = 0.03
    """... and the robot's foot (lowest collision point, previous frame) is this close to
    the floor (m)."""
    plant_position_cost: float = 100.0
    plant_orientation_cost: float = 20.0
    plant_hard: bool = True
    """Planted feet are equality constraints of the QP (exact pin); if a frame's QP is
    infeasible they fall back to FrameTasks with the plant costs above."""
    feet: dict[str, tuple[str, tuple[str, ...]]] = field(default_factory=lambda: dict(DEFAULT_FEET))
    root_body: str = "pelvis"
    joint_names: tuple[str, ...] = g1.JOINT_NAMES
    report_distance: float = 1.0
    """Obstacle distances above this are reported as this value (diagnostics only)."""


@dataclass
class RetargetResult:
    """Solved configurations and per-frame diagnostics."""

    qpos: np.ndarray  # (T, nq) full model qpos (objects included)
    fps: float
    keypoint_names: tuple[str, ...]
    keypoint_error: np.ndarray  # (T, K) m, NaN where the keypoint had weight 0
    max_keypoint_error: np.ndarray  # (T,) m, over keypoints with weight > 0
    min_obstacle_distance: np.ndarray  # (T,) m, signed (< 0 penetration); inf: no obstacles
    foot_names: tuple[str, ...]
    planted: np.ndarray  # (T, nfeet) bool
    foot_slide: np.ndarray  # (T, nfeet) m: horizontal foot motion from t-1 while planted
    min_floor_clearance: np.ndarray  # (T,) m, lowest robot collision point - floor height
    iterations: np.ndarray  # (T,) QP iterations used
    fallback: np.ndarray  # (T,) 0 ok, 1 soft foot pins, 2 no obstacle/floor limits, 3 stuck
    qp_failures: int  # infeasible QPs over the run (each moves its frame one level up)
    solve_time_s: float
    model: mujoco.MjModel = field(repr=False)

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def frames_per_second(self) -> float:
        return self.num_frames / max(self.solve_time_s, 1e-9)

    def summary(self) -> dict[str, float]:
        return {
            "frames": float(self.num_frames),
            "frames_per_second": self.frames_per_second,
            "max_keypoint_error_m": float(np.max(self.max_keypoint_error)),
            "mean_keypoint_error_m": float(np.nanmean(self.keypoint_error)),
            "min_obstacle_distance_m": float(np.min(self.min_obstacle_distance)),
            "max_foot_slide_per_frame_m": float(np.max(self.foot_slide, initial=0.0)),
            "total_foot_slide_m": float(np.sum(self.foot_slide)),
            "min_floor_clearance_m": float(np.min(self.min_floor_clearance)),
            "mean_iterations": float(np.mean(self.iterations)),
            "qp_failures": float(self.qp_failures),
            "frames_with_fallback": float(np.count_nonzero(self.fallback)),
        }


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
        offset = np.asarray(frame[2] if len(frame) == 3 else (0.0, 0.0, 0.0), dtype=np.float64)
        if offset.shape != (3,):
            raise ContactMimicError(f"frame offset {frame[2]!r} must be 3 numbers (m)")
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


def _as_model(scene: Any) -> mujoco.MjModel:
    if isinstance(scene, mujoco.MjModel):
        return scene
    if isinstance(scene, mujoco.MjSpec):
        try:
            return scene.compile()
        except ValueError as exc:
            raise ContactMimicError(f"retarget scene failed to compile: {exc}") from exc
    from contactmimic.sim.scene import SceneCfg, compile_scene

    if isinstance(scene, SceneCfg):
        return compile_scene(scene)
    raise ContactMimicError(
        f"retarget() takes an MjModel, MjSpec or SceneCfg as the scene, got {type(scene).__name__}"
    )


def collision_geoms(model: mujoco.MjModel, body_ids: Sequence[int]) -> list[int]:
    """Geoms of ``body_ids`` that take part in collisions (contype or conaffinity set)."""
    bodies = set(int(b) for b in body_ids)
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in bodies
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def object_geom_ids(model: mujoco.MjModel, obj: Any) -> list[int]:
    """Collision geoms of an object added by ``objects`` (named ``f"{name}/{part}/{i}"``);
    ``obj`` is its name or anything with a ``.name`` (an ObjectCfg)."""
    name = obj if isinstance(obj, str) else getattr(obj, "name", None)
    if not isinstance(name, str) or not name:
        raise ContactMimicError(f"cannot tell the object name of {obj!r}; pass a name")
    prefix = f"{name}/"
    ids = [
        g
        for g in range(model.ngeom)
        if (model.geom(g).name or "").startswith(prefix)
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]
    if not ids:
        raise ContactMimicError(
            f"the retarget model has no collision geom named '{prefix}...'; add the object "
            "to the scene (objects' object_editor) before retargeting"
        )
    return ids


def _geom_ids(model: mujoco.MjModel, geoms: Sequence[int | str]) -> list[int]:
    ids = []
    for g in geoms:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) if isinstance(g, str) else g
        if not 0 <= int(gid) < model.ngeom:
            raise ContactMimicError(f"the retarget model has no geom {g!r} (obstacle_geoms)")
        ids.append(int(gid))
    return ids


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _initial_qpos(
    model: mujoco.MjModel,
    track: KeypointTrack,
    cfg: RetargetCfg,
    root_qadr: int,
    jadr: np.ndarray,
) -> np.ndarray:
    """The G1 default standing pose, moved onto the frame-0 pelvis keypoint and heading."""
    q = model.qpos0.copy()
    q[jadr] = np.array(g1.DEFAULT_JOINT_POS if cfg.joint_names == g1.JOINT_NAMES else 0.0)
    root = np.array([0.0, 0.0, g1.DEFAULT_ROOT_HEIGHT])
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    names = track.names

    def kp(name: str) -> np.ndarray | None:
        if name in names and track.weight(0, names.index(name)) > 0:
            return track.positions[0, names.index(name)]
        return None

    pelvis = kp("pelvis")
    if pelvis is not None:
        root = pelvis.copy()
    if "pelvis" in track.orientations:
        w, x, y, z = track.orientations["pelvis"][0]
        quat = _yaw_quat(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    elif kp("left_hip") is not None and kp("right_hip") is not None:
        left = kp("left_hip") - kp("right_hip")  # the robot's +y axis
        quat = _yaw_quat(np.arctan2(left[1], left[0]) - np.pi / 2)
    q[root_qadr : root_qadr + 3] = root
    q[root_qadr + 3 : root_qadr + 7] = quat
    return q


def _set_object_poses(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    object_poses: Mapping[str, np.ndarray],
    t: int,
) -> None:
    for body, poses in object_poses.items():
        bid = model.body(body).id
        pose = np.asarray(poses[t], dtype=np.float64)
        if model.body_mocapid[bid] >= 0:
            data.mocap_pos[model.body_mocapid[bid]] = pose[:3]
            data.mocap_quat[model.body_mocapid[bid]] = pose[3:] / np.linalg.norm(pose[3:])
            continue
        jnt = model.body_jntadr[bid]
        if jnt < 0 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ContactMimicError(
                f"object_poses: body {body!r} is neither a mocap body nor a free body"
            )
        adr = model.jnt_qposadr[jnt]
        data.qpos[adr : adr + 3] = pose[:3]
        data.qpos[adr + 3 : adr + 7] = pose[3:] / np.linalg.norm(pose[3:])


def retarget(
    track: KeypointTrack,
    scene_spec_or_model: mujoco.MjModel | mujoco.MjSpec | Any,
    cfg: RetargetCfg | None = None,
    obstacle_geoms: Sequence[int | str] = (),
    *,
    objects: Sequence[Any] = (),
    object_poses: Mapping[str, np.ndarray] | None = None,
    init_qpos: np.ndarray | None = None,
    plant: np.ndarray | None = None,
) -> RetargetResult:
    """Solve the G1 configuration of every frame of ``track``.

    Args:
        track: keypoint trajectories (names looked up in ``cfg.keypoint_frames``).
        scene_spec_or_model: the G1 plus obstacles, as an MjModel, MjSpec or SceneCfg.
        cfg: costs and limits (defaults: ``RetargetCfg()``).
        obstacle_geoms: geom names or ids the robot's collision geoms must stay clear of.
        objects: objects (names or ObjectCfg) whose geoms ``f"{name}/..."`` are obstacles.
        object_poses: body name -> (T, 7) pos + wxyz per frame, for mocap or free object
            bodies that move during the clip (all object DoFs are frozen inside a frame).
        init_qpos: (nq,) start configuration; default the standing pose at the frame-0
            pelvis keypoint.
        plant: (T, nfeet) bool, overrides the automatic foot-contact detection.
    """
    problem = _Problem(
        track,
        _as_model(scene_spec_or_model),
        cfg or RetargetCfg(),
        obstacle_geoms,
        objects,
        object_poses,
        init_qpos,
        plant,
    )
    return problem.solve()


class _Problem:
    """Tasks, limits and per-frame state of one retargeting run (see ``retarget``)."""

    def __init__(
        self,
        track: KeypointTrack,
        model: mujoco.MjModel,
        cfg: RetargetCfg,
        obstacle_geoms: Sequence[int | str],
        objects: Sequence[Any],
        object_poses: Mapping[str, np.ndarray] | None,
        init_qpos: np.ndarray | None,
        plant: np.ndarray | None,
    ) -> None:
        self.track, self.model, self.cfg = track, model, cfg
        T = track.num_frames
        unknown = [n for n in track.names if n not in cfg.keypoint_frames]
        if unknown:
            raise ContactMimicError(
                f"keypoint(s) {unknown} have no robot frame; add them to "
                "RetargetCfg.keypoint_frames"
            )
        robot_bodies = robot_body_ids(model, cfg.root_body)
        root_jnt = model.body_jntadr[model.body(cfg.root_body).id]
        if root_jnt < 0 or model.jnt_type[root_jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ContactMimicError(f"robot root body {cfg.root_body!r} has no free joint")
        jadr = joint_qpos_adr(model, cfg.joint_names)
        robot_set = set(int(b) for b in robot_bodies)
        frozen = [d for d in range(model.nv) if int(model.dof_bodyid[d]) not in robot_set]
        robot_geoms = collision_geoms(model, robot_bodies)
        obstacles = _geom_ids(model, obstacle_geoms)
        for obj in objects:
            obstacles += object_geom_ids(model, obj)
        obstacles = sorted(set(obstacles) - set(robot_geoms))
        self.object_poses = dict(object_poses or {})
        for body, poses in self.object_poses.items():
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body) < 0:
                raise ContactMimicError(f"object_poses: the model has no body {body!r}")
            if np.shape(poses) != (T, 7):
                raise ContactMimicError(
                    f"object_poses[{body!r}] has shape {np.shape(poses)}, expected ({T}, 7)"
                )
        self.feet = tuple(cfg.feet)
        self.plant = None if plant is None else np.asarray(plant, dtype=bool)
        if self.plant is not None and self.plant.shape != (T, len(self.feet)):
            raise ContactMimicError(
                f"plant has shape {self.plant.shape}, expected (T, nfeet) = "
                f"({T}, {len(self.feet)}) for feet {self.feet}"
            )

        # Tasks.
        self.pos_tasks = [
            PositionTask(
                model,
                cfg.keypoint_frames[n],
                cfg.position_costs.get(n, cfg.default_position_cost),
                cfg.keypoint_lm_damping,
            )
            for n in track.names
        ]
        self.ori_tasks: dict[int, tuple[mink.FrameTask, np.ndarray]] = {}
        for name in track.orientations:
            ftype, fname = cfg.keypoint_frames[name][:2]
            cost = cfg.orientation_costs.get(name, cfg.default_orientation_cost)
            cost = np.broadcast_to(np.asarray(cost, dtype=np.float64), (3,)).copy()
            task = mink.FrameTask(fname, ftype, position_cost=0.0, orientation_cost=cost)
            self.ori_tasks[track.names.index(name)] = (task, cost)
        self.posture = mink.PostureTask(model, cost=cfg.posture_cost)
        self.smooth = mink.PostureTask(model, cost=cfg.smoothness_cost)
        self.root_smooth = mink.FrameTask(
            cfg.root_body,
            "body",
            position_cost=cfg.root_smoothness_cost[0],
            orientation_cost=cfg.root_smoothness_cost[1],
        )
        self.foot_body = {f: cfg.feet[f][0] for f in self.feet}
        self.pins = {
            f: mink.FrameTask(
                self.foot_body[f],
                "body",
                position_cost=cfg.plant_position_cost,
                orientation_cost=cfg.plant_orientation_cost,
            )
            for f in self.feet
        }
        names = track.names
        self.foot_kp = {
            f: next((names.index(c) for c in cfg.feet[f][1] if c in names), None) for f in self.feet
        }
        self.foot_kp_all = {
            f: {names.index(c) for c in cfg.feet[f][1] if c in names} for f in self.feet
        }

        # Limits and constraints.
        self.limits: list[mink.Limit] = []
        if cfg.joint_limits:
            self.limits.append(mink.ConfigurationLimit(model, gain=cfg.joint_limit_gain))
        if cfg.max_joint_step is not None:
            steps = {j: cfg.max_joint_step / cfg.dt for j in cfg.joint_names}
            self.limits.append(mink.VelocityLimit(model, steps))
        if cfg.max_root_step is not None:
            self.limits.append(
                mink.FreeJointVelocityLimit(
                    model,
                    max_linear_velocity=cfg.max_root_step[0] / cfg.dt,
                    max_angular_velocity=cfg.max_root_step[1] / cfg.dt,
                    joint_name=model.joint(root_jnt).name,
                )
            )
        self.obstacle = ObstacleLimit(
            model,
            [(a, b) for a in robot_geoms for b in obstacles],
            min_distance=cfg.collision_min_distance,
            detection_distance=cfg.collision_detection_distance,
            gain=cfg.collision_gain,
            max_recovery=cfg.max_recovery,
        )
        if cfg.collision_limit not in ("support", "mink"):
            raise ContactMimicError(
                f"RetargetCfg.collision_limit {cfg.collision_limit!r}: use 'support' or 'mink'"
            )
        if cfg.collision_avoidance and len(self.obstacle.pairs):
            if cfg.collision_limit == "mink":
                self.limits.append(
                    mink.CollisionAvoidanceLimit(
                        model,
                        [(robot_geoms, obstacles)],
                        gain=cfg.collision_gain,
                        minimum_distance_from_collisions=cfg.collision_min_distance,
                        collision_detection_distance=cfg.collision_detection_distance,
                    )
                )
            else:
                self.limits.append(self.obstacle)
        self.floor = FloorLimit(
            model,
            robot_geoms,
            height=cfg.floor_height,
            clearance=cfg.floor_min_clearance,
            detection_distance=cfg.floor_detection_distance,
            gain=cfg.floor_gain,
            relaxation=cfg.floor_relaxation,
            max_recovery=cfg.max_recovery,
        )
        if cfg.floor_limit:
            self.limits.append(self.floor)
        self.step_limits = [
            lim
            for lim in self.limits
            if not isinstance(lim, (ObstacleLimit, FloorLimit, mink.CollisionAvoidanceLimit))
        ]
        self.constraints: list[mink.Task] = [mink.DofFreezingTask(model, frozen)] if frozen else []
        self.foot_geoms = {
            f: collision_geoms(model, [model.body(self.foot_body[f]).id]) for f in self.feet
        }
        self.foot_rows = {f: np.isin(self.floor.geom, self.foot_geoms[f]) for f in self.feet}

        # Start configuration and posture target.
        if init_qpos is None:
            q0 = _initial_qpos(model, track, cfg, int(model.jnt_qposadr[root_jnt]), jadr)
        else:
            q0 = np.asarray(init_qpos, dtype=np.float64).copy()
            if q0.shape != (model.nq,):
                raise ContactMimicError(f"init_qpos has shape {q0.shape}, expected ({model.nq},)")
        nominal = q0.copy()
        if cfg.posture_joint_pos is not None:
            nominal[jadr] = np.asarray(cfg.posture_joint_pos, dtype=np.float64)
        elif tuple(cfg.joint_names) == g1.JOINT_NAMES:
            nominal[jadr] = np.asarray(g1.DEFAULT_JOINT_POS)
        self.posture.set_target(nominal)
        self.configuration = mink.Configuration(model, q0)
        self.anchored: set[str] = set()
        self.failures = 0

    def _planted_feet(self, t: int) -> set[str]:
        """Feet pinned in frame t; a foot's pin target is set when its plant begins."""
        cfg, track = self.cfg, self.track
        if not cfg.foot_planting or t == 0:
            self.anchored.clear()
            return set()
        _, z_all = self.floor.heights(self.configuration.data)
        pinned = set()
        for fi, f in enumerate(self.feet):
            if self.plant is not None:
                on = bool(self.plant[t, fi])
            else:
                k = self.foot_kp[f]
                on = k is not None and track.weight(t, k) > 0 and track.weight(t - 1, k) > 0
                if on:
                    step = np.linalg.norm(track.positions[t, k] - track.positions[t - 1, k])
                    z = z_all[self.foot_rows[f]]
                    on = step < cfg.plant_speed and z.size > 0 and z.min() < cfg.plant_height
            if not on:
                self.anchored.discard(f)
                continue
            if f not in self.anchored:  # the previous frame's solved foot pose
                self.pins[f].set_target_from_configuration(self.configuration)
                self.anchored.add(f)
            pinned.add(f)
        return pinned

    def _tasks(self, t: int, pinned: set[str], prev_q: np.ndarray | None) -> list[mink.Task]:
        track = self.track
        tasks: list[mink.Task] = [self.posture]
        skip = set().union(*(self.foot_kp_all[f] for f in pinned))
        for k, task in enumerate(self.pos_tasks):
            w = track.weight(t, k)
            if w > 0 and k not in skip:
                task.target = track.positions[t, k]
                task.set_cost(task.base_cost * w)
                tasks.append(task)
        for k, (task, cost) in self.ori_tasks.items():
            w = track.weight(t, k)
            if w > 0 and k not in skip:
                task.set_orientation_cost(cost * w)
                rot = mink.SO3(track.orientations[track.names[k]][t])
                task.set_target(mink.SE3.from_rotation_and_translation(rot, np.zeros(3)))
                tasks.append(task)
        if prev_q is not None:
            self.smooth.set_target(prev_q)
            self.root_smooth.set_target_from_configuration(self.configuration)
            tasks += [self.smooth, self.root_smooth]
        return tasks

    def _iterate(self, tasks: list[mink.Task], pinned: set[str], n_iter: int) -> tuple[int, int]:
        """QP iterations of one frame: (steps taken, fallback level reached).

        Fallback levels, each entered when the QP of the level before is infeasible:
        0 exact (hard) foot pins and all limits; 1 soft pins (FrameTasks); 2 soft pins
        without the obstacle and floor limits; 3 the frame stops where it is."""
        cfg, conf = self.cfg, self.configuration
        pins = [self.pins[f] for f in pinned]
        level = 0 if cfg.plant_hard and pins else 1
        used = 0
        while used < n_iter and level < 3:
            hard = level == 0
            # A hard-pinned foot fixes its own height: its floor rows would only conflict.
            self.floor.exclude = {g for f in pinned for g in self.foot_geoms[f]} if hard else set()
            try:
                vel = mink.solve_ik(
                    conf,
                    tasks if hard else tasks + pins,
                    cfg.dt,
                    cfg.solver,
                    damping=cfg.damping,
                    limits=self.limits if level < 2 else self.step_limits,
                    constraints=self.constraints + pins if hard else self.constraints,
                )
            except mink.NoSolutionFound:
                self.failures += 1
                level += 1
                continue
            conf.integrate_inplace(vel, cfg.dt)
            used += 1
            if np.max(np.abs(vel * cfg.dt)) < cfg.tol:
                break
        return used, level if pins or level > 1 else 0

    def solve(self) -> RetargetResult:
        cfg, track, model = self.cfg, self.track, self.model
        data = self.configuration.data
        T, K, nf = track.num_frames, len(track.names), len(self.feet)
        qpos = np.zeros((T, model.nq))
        kp_err = np.full((T, K), np.nan)
        min_dist = np.full(T, np.inf)
        planted = np.zeros((T, nf), dtype=bool)
        slide = np.zeros((T, nf))
        clearance = np.zeros(T)
        iters = np.zeros(T, dtype=np.int64)
        fallback = np.zeros(T, dtype=np.int64)
        foot_ids = [model.body(self.foot_body[f]).id for f in self.feet]
        prev_xy = np.zeros((nf, 2))
        start = time.perf_counter()
        for t in range(T):
            if self.object_poses:
                _set_object_poses(model, data, self.object_poses, t)
                self.configuration.update()
            pinned = self._planted_feet(t)
            tasks = self._tasks(t, pinned, qpos[t - 1] if t > 0 else None)
            n_iter = cfg.first_frame_iters if t == 0 else cfg.max_iters
            iters[t], fallback[t] = self._iterate(tasks, pinned, n_iter)
            qpos[t] = self.configuration.q

            for k, task in enumerate(self.pos_tasks):
                if track.weight(t, k) > 0:
                    kp_err[t, k] = np.linalg.norm(
                        task.position(self.configuration) - track.positions[t, k]
                    )
            if len(self.obstacle.pairs):
                min_dist[t] = self.obstacle.min_distance_of(data, cfg.report_distance)
            _, z_all = self.floor.heights(data)
            clearance[t] = z_all.min() if z_all.size else np.inf
            xy = data.xpos[foot_ids, :2].copy()
            planted[t] = [f in pinned for f in self.feet]
            if t > 0:
                both = planted[t] & planted[t - 1]
                slide[t] = np.where(both, np.linalg.norm(xy - prev_xy, axis=1), 0.0)
            prev_xy = xy
        elapsed = time.perf_counter() - start
        valid = ~np.isnan(kp_err)
        max_err = np.where(valid, kp_err, 0.0).max(axis=1) if K else np.zeros(T)
        return RetargetResult(
            qpos=qpos,
            fps=track.fps,
            keypoint_names=track.names,
            keypoint_error=kp_err,
            max_keypoint_error=max_err,
            min_obstacle_distance=min_dist,
            foot_names=self.feet,
            planted=planted,
            foot_slide=slide,
            min_floor_clearance=clearance,
            iterations=iters,
            fallback=fallback,
            qp_failures=self.failures,
            solve_time_s=elapsed,
            model=model,
        )


def keypoints_from_qpos(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    fps: float,
    names: Sequence[str] | None = None,
    orientations: Sequence[str] = ("pelvis", "torso"),
    keypoint_frames: Mapping[str, FrameRef] | None = None,
) -> KeypointTrack:
    """Keypoints of robot configurations (T, nq) by forward kinematics: e.g. to re-retarget
    a solved motion around inflated geometry, or to test the solver on reachable targets."""
    frames = dict(keypoint_frames or DEFAULT_KEYPOINT_FRAMES)
    names = tuple(names) if names is not None else tuple(frames)
    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    points = []
    for n in names:
        if n not in frames:
            raise ContactMimicError(f"keypoint {n!r} has no robot frame in keypoint_frames")
        points.append(FramePoint(model, frames[n]))
    data = mujoco.MjData(model)
    pos = np.zeros((qpos.shape[0], len(names), 3))
    ori = {n: np.zeros((qpos.shape[0], 4)) for n in orientations if n in names}
    for t in range(qpos.shape[0]):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        for k, (n, fp) in enumerate(zip(names, points, strict=True)):
            pos[t, k] = fp.point(data)
            if n in ori:
                mujoco.mju_mat2Quat(ori[n][t], fp.xmat(data).ravel())
    return KeypointTrack(fps=fps, names=names, positions=pos, orientations=ori)


def qpos_to_clip(
    mjm: mujoco.MjModel,
    qpos: np.ndarray,
    fps: float,
    metadata: Mapping[str, Any] | None = None,
    *,
    object_name: str = "",
    object_part_names: Sequence[str] = (),
    object_pose: np.ndarray | None = None,
    object_body: str | None = None,
    contact_labels: np.ndarray | None = None,
    contact_body_names: Sequence[str] = g1.CONTACT_BODIES,
    joint_names: Sequence[str] = g1.JOINT_NAMES,
    root_body: str = "pelvis",
) -> MotionClip:
    """A v1 MotionClip from solved configurations (T, nq) of ``mjm`` (robot + objects).

    Body poses are C MuJoCo forward kinematics of the robot's bodies (its kinematic tree
    only, depth-first as in robots/g1/g1.xml); velocities are finite differences
    (``contactmimic.motion.fk``). ``object_pose`` (T, 7) is stored as given; with
    ``object_body`` (a free body of ``mjm``) and no ``object_pose`` it is read from FK.
    ``metadata`` overrides ``default_metadata()`` fields."""
    qpos = np.asarray(qpos, dtype=np.float64)
    ids = robot_body_ids(mjm, root_body)
    body_pos, body_quat = body_poses(mjm, qpos, ids)
    if object_pose is None and object_body is not None:
        bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, object_body)
        if bid < 0:
            raise ContactMimicError(f"qpos_to_clip: the model has no body {object_body!r}")
        opos, oquat = body_poses(mjm, qpos, [bid])
        object_pose = np.concatenate((opos[:, 0], oquat[:, 0]), axis=-1)
    jp = qpos[:, joint_qpos_adr(mjm, joint_names)]
    root_index = int(np.flatnonzero(ids == mjm.body(root_body).id)[0])
    return clip_from_poses(
        fps,
        joint_names,
        jp,
        [mjm.body(int(i)).name for i in ids],
        body_pos,
        body_quat,
        root_index=root_index,
        contact_body_names=tuple(contact_body_names),
        contact_labels=None if contact_labels is None else np.asarray(contact_labels, np.uint8),
        object_name=object_name,
        object_part_names=tuple(object_part_names),
        object_pose=None if object_pose is None else np.asarray(object_pose, np.float32),
        metadata=default_metadata(**dict(metadata or {})),
    )
