"""The per-frame QP of the whole-body IK (``retarget.ik``): ``_Problem`` builds the tasks,
limits and constraints of one run and solves every frame with mink and DAQP (warm start,
foot planting, fallback levels), collecting the diagnostics of ``RetargetResult``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import mink
import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.retarget.ik_config import KeypointTrack, RetargetCfg, RetargetResult
from contactmimic.retarget.ik_scene import _set_object_poses, collision_geoms
from contactmimic.retarget.ik_setup import (
    RobotGeometry,
    initial_qpos,
    posture_costs,
    pressed_pairs,
    robot_geometry,
)
from contactmimic.retarget.ik_terms import FloorLimit, ObstacleLimit, PositionTask
from contactmimic.robots.g1 import constants as g1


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
        unknown = [n for n in track.names if n not in cfg.keypoint_frames]
        if unknown:
            raise ContactMimicError(
                f"keypoint(s) {unknown} have no robot frame; add them to "
                "RetargetCfg.keypoint_frames"
            )
        robot = robot_geometry(model, cfg, obstacle_geoms, objects)
        self._take_frames(object_poses, plant)
        self._build_tasks()
        self._build_limits(robot)
        self._build_start(robot, init_qpos)

    def _take_frames(self, object_poses: Mapping[str, np.ndarray] | None,
                     plant: np.ndarray | None) -> None:
        """The per-frame inputs beside the keypoints, checked against the track's length:
        the moving objects' poses and the feet's plant flags."""
        model, T = self.model, self.track.num_frames
        self.object_poses = dict(object_poses or {})
        for body, poses in self.object_poses.items():
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body) < 0:
                raise ContactMimicError(f"object_poses: the model has no body {body!r}")
            if np.shape(poses) != (T, 7):
                raise ContactMimicError(
                    f"object_poses[{body!r}] has shape {np.shape(poses)}, expected ({T}, 7)"
                )
        self.feet = tuple(self.cfg.feet)
        self.plant = None if plant is None else np.asarray(plant, dtype=bool)
        if self.plant is not None and self.plant.shape != (T, len(self.feet)):
            raise ContactMimicError(
                f"plant has shape {self.plant.shape}, expected (T, nfeet) = "
                f"({T}, {len(self.feet)}) for feet {self.feet}"
            )

    def _build_tasks(self) -> None:
        """The keypoint position and orientation tasks, posture, smoothness and the foot
        pins (with the keypoints each foot carries)."""
        model, cfg, track = self.model, self.cfg, self.track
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
        self.posture = mink.PostureTask(model, cost=posture_costs(model, cfg))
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

    def _build_limits(self, robot: RobotGeometry) -> None:
        """The joint, step, obstacle and floor limits, the limits of the fallback level
        without obstacle and floor, and the frozen non-robot DoFs."""
        model, cfg = self.model, self.cfg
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
                    joint_name=model.joint(robot.root_joint).name,
                )
            )
        robot_geoms, obstacles = robot.geoms, robot.obstacles
        pairs = pressed_pairs(model, [(a, b) for a in robot_geoms for b in obstacles], cfg)
        self.obstacle = ObstacleLimit(
            model,
            pairs,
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
        frozen = robot.frozen_dofs
        self.constraints: list[mink.Task] = [mink.DofFreezingTask(model, frozen)] if frozen else []
        self.foot_geoms = {
            f: collision_geoms(model, [model.body(self.foot_body[f]).id]) for f in self.feet
        }
        self.foot_rows = {f: np.isin(self.floor.geom, self.foot_geoms[f]) for f in self.feet}

    def _build_start(self, robot: RobotGeometry, init_qpos: np.ndarray | None) -> None:
        """The start configuration (``init_qpos``, else the standing pose on the frame-0
        keypoints) and the posture target."""
        model, cfg, jadr = self.model, self.cfg, robot.joint_qpos_adr
        if init_qpos is None:
            q0 = initial_qpos(model, self.track, cfg, int(model.jnt_qposadr[robot.root_joint]),
                              jadr)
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
                    on = bool(step < cfg.plant_speed and z.size > 0
                              and z.min() < cfg.plant_height)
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
        for k, (frame_task, cost) in self.ori_tasks.items():
            w = track.weight(t, k)
            if w > 0 and k not in skip:
                frame_task.set_orientation_cost(cost * w)
                rot = mink.SO3(track.orientations[track.names[k]][t])
                frame_task.set_target(mink.SE3.from_rotation_and_translation(rot, np.zeros(3)))
                tasks.append(frame_task)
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
        pins: list[mink.Task] = [self.pins[f] for f in pinned]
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
