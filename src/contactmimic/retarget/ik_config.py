"""Inputs, settings and outputs of the whole-body IK (``retarget.ik``).

``KeypointTrack`` holds the keypoint trajectories to retarget, ``RetargetCfg`` the costs,
limits and solver settings of the per-frame QP, ``RetargetResult`` the solved
configurations and per-frame diagnostics; ``DEFAULT_KEYPOINT_FRAMES`` and friends map the
keypoints to G1 frames and weigh them (``docs/retarget.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.retarget.keypoints import ROOT_KEYPOINT
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import retarget as g1_retarget

FrameRef = tuple[str, str] | tuple[str, str, tuple[float, float, float]]
"""(frame type, frame name[, offset]): type "body" (origin), "site" or "geom" (centre); the
optional offset (m) is a point fixed in that frame (e.g. the toe on the foot body)."""

DEFAULT_KEYPOINT_FRAMES: dict[str, FrameRef] = dict(g1_retarget.KEYPOINT_FRAMES)
"""Keypoint name -> robot frame (the G1's, ``robots/g1/retarget.py``). Only the keypoints
a track lists are used."""

DEFAULT_POSITION_COSTS: dict[str, float] = {
    ROOT_KEYPOINT: 10.0,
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

DEFAULT_FEET: dict[str, tuple[str, tuple[str, ...]]] = dict(g1_retarget.FEET)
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
        default_factory=lambda: {ROOT_KEYPOINT: 2.0, "torso": 2.0}
    )
    """Orientation cost (per rad), used for keypoints the track gives an orientation for;
    a 3-tuple weighs the frame's local axes (e.g. (0, 0, c) ~ heading only for the pelvis)."""
    default_orientation_cost: float = 1.0
    posture_cost: float = 0.02
    """Pull (per rad) of every robot joint toward ``posture_joint_pos`` (regulariser)."""
    joint_posture_costs: dict[str, float] = field(
        default_factory=lambda: dict(g1_retarget.JOINT_POSTURE_COSTS))
    """Joints whose posture pull is stronger than ``posture_cost``: the torso does not roll or
    twist unless the keypoints ask for it. With the uniform 0.02 a mirror-symmetric T-pose
    retargeted to a twisted, rolled torso (waist roll at its 0.52 rad limit) that met the
    keypoints 7 mm better: the symmetric pose was a saddle of the cost."""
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
    pressed_pairs: tuple[tuple[tuple[str, ...], str], ...] = ()
    """(robot geom names, obstacle geom-name prefix) pairs kept ``collision_min_distance``
    from the obstacle geoms' shrunk twins (``<geom>/pressed``, added to the scene by
    ``objects.mjcf.pressed_twin_editor``) instead of from the geoms: the task contacts,
    which then rest the twins' shrink closer, into the surface, so a body the reference
    puts on a surface presses on it as a servo-held robot must to feel a force."""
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
    root_body: str = g1.ROOT_BODY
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
