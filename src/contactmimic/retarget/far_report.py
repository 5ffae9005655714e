"""What a far variant of an authored clip changed: how far the target bodies moved from the
original poses, and the clearance they keep from the original target parts."""

from __future__ import annotations

import mujoco
import numpy as np

from contactmimic.objects.parts import ObjectCfg
from contactmimic.retarget.authoring import MotionScript
from contactmimic.robots.g1 import constants as g1


def shift_report(
    m: mujoco.MjModel,
    q: np.ndarray,
    q_far: np.ndarray,
    labels: np.ndarray,
    body_idx: list[int],
    part_idx: list[int],
) -> dict[str, float]:
    """Mean and max displacement of the target bodies between original and far poses,
    over the frames where the original had the target contact."""
    from contactmimic.motion.fk import body_poses

    ids = [m.body(g1.CONTACT_BODIES[b]).id for b in body_idx]
    p0, _ = body_poses(m, q, ids)
    p1, _ = body_poses(m, q_far, ids)
    shift = np.linalg.norm(p1 - p0, axis=-1)  # (T, nb)
    mask = labels[:, body_idx][:, :, part_idx].any(-1).astype(bool)
    if not mask.any():
        return {
            "shift_mean_m": float("nan"),
            "shift_min_m": float("nan"),
            "shift_max_m": float("nan"),
        }
    return {
        "shift_mean_m": float(shift[mask].mean()),
        "shift_min_m": float(shift[mask].min()),
        "shift_max_m": float(shift[mask].max()),
    }


def far_key(inflation_m: float) -> str:
    """The report's key of a far variant: its inflation in millimetres, e.g. ``75mm``."""
    return f"{round(inflation_m * 1000)}mm"


def _clearance(
    m: mujoco.MjModel,
    qpos: np.ndarray,
    obj: ObjectCfg,
    script: MotionScript,
    poses: np.ndarray | None,
) -> np.ndarray:
    """(T, target bodies, target parts) distance of body geoms to the original parts."""
    from contactmimic.retarget.labels import contact_distances

    d = contact_distances(m, qpos, obj, object_pose=poses, distmax=1.0)
    body_idx = [g1.CONTACT_BODIES.index(b) for b in script.target_bodies]
    part_idx = [obj.part_names.index(p) for p in script.target_parts]
    return d[:, body_idx][:, :, part_idx]


def far_report(
    m: mujoco.MjModel,
    q: np.ndarray,
    q_far: np.ndarray,
    obj: ObjectCfg,
    script: MotionScript,
    poses: tuple[np.ndarray | None, np.ndarray | None],
    labels: np.ndarray,
) -> dict[str, float]:
    """How far the far clip keeps the target bodies from the (original) target parts: the
    clearance gained over the frames where the original had the contact, and the smallest
    clearance of the far clip overall. ``poses``: the object tracks of the original and
    the far clip."""
    d0 = _clearance(m, q, obj, script, poses[0])
    d1 = _clearance(m, q_far, obj, script, poses[1])
    body_idx = [g1.CONTACT_BODIES.index(b) for b in script.target_bodies]
    part_idx = [obj.part_names.index(p) for p in script.target_parts]
    mask = labels[:, body_idx][:, :, part_idx].astype(bool)
    gain = (d1 - d0)[mask]
    return {
        "far_clearance_gain_mean_m": float(gain.mean()) if gain.size else float("nan"),
        "far_clearance_gain_min_m": float(gain.min()) if gain.size else float("nan"),
        "far_min_clearance_to_target_m": float(np.nanmin(d1)),
    }
