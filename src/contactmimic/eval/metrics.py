"""Per-episode metrics of the paper's evaluation (docs/metrics.md), on recorded rollouts.

A rollout holds per-step arrays of one batch of episodes (E episodes in parallel worlds) and
a per-step ``alive`` mask (an episode stops counting once it fails)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Rollout:
    dt: float
    alive: np.ndarray  # (T, E) bool: the step counts for the episode
    failed: np.ndarray  # (E,) bool: the episode ended by a termination before the clip end
    force: np.ndarray  # (T, E, B, P) |F| (N) per (body, part)
    target_parts: tuple[int, ...]
    body_pos: np.ndarray  # (T, E, K, 3) tracked robot bodies, world
    ref_body_pos: np.ndarray  # (T, E, K, 3) reference bodies (re-expressed around the robot)
    pelvis_index: int  # row of the pelvis in the K tracked bodies
    key_torque: np.ndarray  # (T, E) N m at the task's key joint
    object_pos: np.ndarray | None = None
    """(T, E, 3) the free object, or (T, E, K, 3) each of K free objects; None: none."""
    threshold: float = 1.0


def _mean_over_alive(x: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """(T, E) -> (E,) mean over the steps where ``alive``."""
    n = alive.sum(0)
    return np.where(n > 0, (x * alive).sum(0) / np.maximum(n, 1), np.nan)


def contact_bodies(r: Rollout) -> np.ndarray:
    """(E,) mean number of bodies touching a target part (|F| > threshold) per step."""
    touching = (r.force[..., list(r.target_parts)] > r.threshold).any(-1).sum(-1)  # (T, E)
    return _mean_over_alive(touching.astype(float), r.alive)


def _target_impulse(r: Rollout) -> np.ndarray:
    """(T, E) |F| dt summed over bodies and target parts: one control step's impulse (N s)."""
    return r.force[..., list(r.target_parts)].sum((-1, -2)) * r.dt


def contact_impulse(r: Rollout) -> np.ndarray:
    """(E,) mean over the episode's steps of one step's |F| dt on the target parts (N s):
    the paper's figure (2.18 N s at dt 0.02 s is a ~109 N mean force)."""
    return _mean_over_alive(_target_impulse(r), r.alive)


def episode_impulse(r: Rollout) -> np.ndarray:
    """(E,) sum over the episode of |F| dt on the target parts (N s)."""
    return (_target_impulse(r) * r.alive).sum(0)


def key_joint_torque(r: Rollout) -> np.ndarray:
    """(E,) mean (signed) torque at the key joint (N m)."""
    return _mean_over_alive(r.key_torque, r.alive)


def mpjpe_cm(r: Rollout) -> np.ndarray:
    """(E,) mean per-joint position error of the tracked bodies, pelvis-relative (cm)."""
    p = r.body_pos - r.body_pos[:, :, r.pelvis_index : r.pelvis_index + 1]
    q = r.ref_body_pos - r.ref_body_pos[:, :, r.pelvis_index : r.pelvis_index + 1]
    err = np.linalg.norm(p - q, axis=-1).mean(-1)  # (T, E)
    return 100.0 * _mean_over_alive(err, r.alive)


def low_root_heights(r: Rollout, within_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(T, E) the robot root's height minus the reference root's (cm), and (T, E) bool the
    counted steps: alive, with the reference root within ``within_m`` of its lowest in the
    rollout (where a reference goes down onto an object, e.g. Sit-And-Squat's seat)."""
    root = r.body_pos[:, :, r.pelvis_index, 2]
    ref = r.ref_body_pos[:, :, r.pelvis_index, 2]
    low = ref <= ref.min(0, keepdims=True) + within_m
    return 100.0 * (root - ref), r.alive & low


def low_root_offset_cm(r: Rollout, within_m: float = 0.05) -> np.ndarray:
    """(E,) the mean over each episode's ``low_root_heights`` steps: how far above the
    reference's lowest the policy stays. Contact tasks' on/off check reports it per set
    (``rl/on_off_check.py``), ``tools/label_off_depth.py`` beside the object removed."""
    offset, counted = low_root_heights(r, within_m)
    return _mean_over_alive(offset, counted)


def object_displacement(r: Rollout) -> np.ndarray:
    """(E,) distance between the free object's first and last position of the episode (m);
    with several free objects, the largest of their displacements."""
    if r.object_pos is None:
        return np.full(r.alive.shape[1], np.nan)
    pos = r.object_pos if r.object_pos.ndim == 4 else r.object_pos[:, :, None]
    last = np.maximum(r.alive.sum(0) - 1, 0)
    end = pos[last, np.arange(r.alive.shape[1])]  # (E, K, 3)
    return np.linalg.norm(end - pos[0], axis=-1).max(axis=-1)


METRICS = {
    "contact_bodies": contact_bodies,
    "contact_impulse_Ns": contact_impulse,
    "episode_impulse_Ns": episode_impulse,
    "key_joint_torque_Nm": key_joint_torque,
    "mpjpe_cm": mpjpe_cm,
    "object_displacement_m": object_displacement,
}


def summarize(r: Rollout) -> dict[str, dict[str, float]]:
    """Mean and std over episodes of every metric, plus the failure rate."""
    out = {}
    for name, fn in METRICS.items():
        v = fn(r)
        v = v[np.isfinite(v)]
        out[name] = {"mean": float(v.mean()) if v.size else float("nan"),
                     "std": float(v.std()) if v.size else float("nan")}
    out["failure_rate"] = {"mean": float(r.failed.mean()), "std": float(r.failed.std())}
    return out
