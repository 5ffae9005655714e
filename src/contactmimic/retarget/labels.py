"""Reference contact labels from a retargeted trajectory (paper sec. 3.2, appendix C).

Rule: at frame t, robot body b touches object part p (``c[t, b, p] = 1``) when

* the distance between b's collision geoms and p's geoms is below ``threshold``
  (1 cm), and
* p is the part nearest to b at that frame (one part per body per frame; on an exact tie
  the part defined first wins).

Distances are MuJoCo's ``mj_geomDistance`` (signed: negative when the geoms overlap) on the
host model, after ``mj_kinematics`` of each frame. A body's distance to a part is the
minimum over (body geom, part geom) pairs.

A contact's approach and release are labelled with it: where the origin of b stays within
``approach`` (5 cm, the contact reward's delta) of p over an unbroken run of frames that
contains a labelled frame, the whole run is labelled (at frames where b touches no other
part). The contact reward penalises an unlabelled pair whose body origin is closer than
delta (paper section 3.1); without this a reference that puts a hand down on a table is
penalised over the few frames before the hand lands.

The conditioning vector of the policy is ``labels.max(axis=2)``
(:func:`conditioning_labels`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.objects.mjcf import object_qpos_adr, part_geom_ids, set_object_pose
from contactmimic.objects.parts import ObjectCfg
from contactmimic.robots.g1 import constants as g1

DEFAULT_THRESHOLD = 0.01
"""Contact threshold of the paper (m)."""
DEFAULT_APPROACH = 0.05
"""Origin distance (m) over which a contact's approach and release are labelled with it:
the contact reward's delta."""


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each run of True in a 1-D bool array."""
    edges = np.diff(np.concatenate(([0], np.asarray(mask, dtype=np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist(), strict=True))


def _body_geom_ids(
    mjm: mujoco.MjModel, bodies: Sequence[str], body_geoms: Mapping[str, Sequence[str]]
) -> list[tuple[int, ...]]:
    out = []
    for b in bodies:
        if b not in body_geoms:
            raise ContactMimicError(f"no collision geoms listed for body '{b}' in body_geoms")
        ids = []
        for name in body_geoms[b]:
            gid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, name)
            if gid < 0:
                raise ContactMimicError(
                    f"geom '{name}' (of body '{b}') is not in the model; check body_geoms"
                )
            ids.append(int(gid))
        if not ids:
            raise ContactMimicError(f"body '{b}' has an empty geom list in body_geoms")
        out.append(tuple(ids))
    return out


def _object_poses(obj: ObjectCfg, object_pose: np.ndarray | None, T: int) -> np.ndarray | None:
    """(T, 7) object poses (pos, quat wxyz), or None to keep the one in qpos."""
    if object_pose is None:
        return None
    pose = np.asarray(object_pose, dtype=np.float64)
    if pose.shape == (7,):
        pose = np.broadcast_to(pose, (T, 7))
    if pose.shape != (T, 7):
        raise ContactMimicError(
            f"object_pose must be (7,) or (T={T}, 7) = pos + quat (w, x, y, z), got {pose.shape}"
        )
    return pose


def _full_qpos(mjm: mujoco.MjModel, qpos: np.ndarray, obj: ObjectCfg) -> tuple[np.ndarray, bool]:
    """qpos as (T, nq) of the model; True when the object's pose came with it."""
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[0] == 0:
        raise ContactMimicError(f"qpos must be (T, nq) with T >= 1, got shape {qpos.shape}")
    if qpos.shape[1] == mjm.nq:
        return qpos, not obj.fixed
    if not obj.fixed and qpos.shape[1] == mjm.nq - 7:
        adr = object_qpos_adr(mjm, obj)
        full = np.zeros((qpos.shape[0], mjm.nq))
        keep = np.r_[0:adr, adr + 7 : mjm.nq]
        full[:, keep] = qpos
        return full, False
    raise ContactMimicError(
        f"qpos has {qpos.shape[1]} columns but the model has nq={mjm.nq}"
        + ("" if obj.fixed else f" (or {mjm.nq - 7} without the object's free joint)")
    )


def _frames(mjm: mujoco.MjModel, qpos: np.ndarray, obj: ObjectCfg,
            object_pose: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """(T, nq) full qpos and the (T, 7) object pose to set per frame, or None where the
    object's pose comes with qpos (a free object's joint)."""
    full, pose_in_qpos = _full_qpos(mjm, qpos, obj)
    poses = _object_poses(obj, object_pose, full.shape[0])
    if poses is None and not pose_in_qpos:
        poses = np.broadcast_to(np.array([*obj.pos, *obj.quat]), (full.shape[0], 7))
    return full, poses


def contact_distances(
    mjm: mujoco.MjModel,
    qpos: np.ndarray,
    obj: ObjectCfg,
    contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
    body_geoms: Mapping[str, Sequence[str]] = g1.CONTACT_GEOMS,
    object_pose: np.ndarray | None = None,
    distmax: float = 0.05,
) -> np.ndarray:
    """(T, nB, nParts) float64 distance (m) between each body's collision geoms and each
    part of ``obj``, per frame; values >= ``distmax`` are reported as ``distmax``.

    ``mjm`` must contain the object (``object_editor(obj)``). ``qpos`` is (T, nq); for a free
    object it may also be (T, nq - 7), the model's qpos without the object's free joint.
    The object's world pose per frame is ``object_pose`` ((7,) or (T, 7): pos + quat
    w, x, y, z) when given, else the free joint's part of a full qpos, else ``obj.pos`` /
    ``obj.quat``.
    """
    full, poses = _frames(mjm, qpos, obj, object_pose)
    T = full.shape[0]
    body_ids = _body_geom_ids(mjm, contact_bodies, body_geoms)
    parts = part_geom_ids(mjm, obj)
    robot_geoms = np.array(sorted({g for ids in body_ids for g in ids}))
    obj_geoms = np.array([g for ids in parts.values() for g in ids])
    rpos = {int(g): k for k, g in enumerate(robot_geoms)}
    opos = {int(g): k for k, g in enumerate(obj_geoms)}
    reach = mjm.geom_rbound[robot_geoms][:, None] + mjm.geom_rbound[obj_geoms][None, :] + distmax

    data = mujoco.MjData(mjm)
    out = np.full((T, len(contact_bodies), len(parts)), distmax)
    pair = np.full((len(robot_geoms), len(obj_geoms)), distmax)
    for t in range(T):
        data.qpos[:] = full[t]
        if poses is not None:
            set_object_pose(mjm, data, obj, poses[t, :3], poses[t, 3:])
        mujoco.mj_kinematics(mjm, data)
        xr = data.geom_xpos[robot_geoms]
        xo = data.geom_xpos[obj_geoms]
        near = np.linalg.norm(xr[:, None, :] - xo[None, :, :], axis=-1) < reach
        pair.fill(distmax)
        for i, j in zip(*np.nonzero(near), strict=True):
            pair[i, j] = mujoco.mj_geomDistance(
                mjm, data, int(robot_geoms[i]), int(obj_geoms[j]), distmax, None
            )
        for b, ids in enumerate(body_ids):
            rows = pair[[rpos[g] for g in ids]]
            for p, pids in enumerate(parts.values()):
                out[t, b, p] = rows[:, [opos[g] for g in pids]].min()
    return np.minimum(out, distmax)


def labels_from_distances(
    distances: np.ndarray, threshold: float = DEFAULT_THRESHOLD
) -> np.ndarray:
    """(T, nB, nParts) uint8 labels from :func:`contact_distances`: 1 at the nearest part
    of each body when that distance is below ``threshold``."""
    d = np.asarray(distances)
    nearest = d.argmin(axis=-1)  # first part on ties
    labels = np.zeros(d.shape, dtype=np.uint8)
    touching = np.take_along_axis(d, nearest[..., None], axis=-1)[..., 0] < threshold
    np.put_along_axis(labels, nearest[..., None], touching[..., None].astype(np.uint8), axis=-1)
    return labels


def origin_distances(
    mjm: mujoco.MjModel,
    qpos: np.ndarray,
    obj: ObjectCfg,
    contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
    object_pose: np.ndarray | None = None,
) -> np.ndarray:
    """(T, nB, nParts) distance (m) of each body's origin from the surface of each part, 0
    inside it: the contact reward's d(b, p) (``objects/distance.py``); arguments as
    :func:`contact_distances`."""
    import torch

    from contactmimic.objects.distance import build_part_geometry
    from contactmimic.objects.mjcf import object_body_id

    full, poses = _frames(mjm, qpos, obj, object_pose)
    T = full.shape[0]
    bodies = [mjm.body(b).id for b in contact_bodies]
    obody = object_body_id(mjm, obj)
    data = mujoco.MjData(mjm)
    points = np.zeros((T, len(bodies), 3))
    frame = np.zeros((T, 7))
    for t in range(T):
        data.qpos[:] = full[t]
        if poses is not None:
            set_object_pose(mjm, data, obj, poses[t, :3], poses[t, 3:])
        mujoco.mj_kinematics(mjm, data)
        points[t] = data.xpos[bodies]
        frame[t] = np.r_[data.xpos[obody], data.xquat[obody]]
    geo = build_part_geometry(obj, dtype=torch.float64)
    f = torch.as_tensor(frame)[:, None]
    d = geo.distance(torch.as_tensor(points), f[..., :3], f[..., 3:])
    return d.clamp(min=0.0).numpy()


def extend_over_approach(labels: np.ndarray, origin_distance: np.ndarray,
                         approach: float = DEFAULT_APPROACH) -> np.ndarray:
    """``labels`` with each contact's approach and release labelled (module docstring):
    every unbroken run of frames with the origin of b within ``approach`` of p that holds a
    labelled frame is labelled where b touches no other part."""
    out = np.array(labels, dtype=np.uint8, copy=True)
    near = np.asarray(origin_distance) < approach
    _, nb, npart = out.shape
    for b in range(nb):
        for p in range(npart):
            for start, n in runs(near[:, b, p]):
                seg = slice(start, start + n)
                if labels[seg, b, p].any():
                    free = np.asarray(labels)[seg, b].sum(-1) == 0
                    out[seg, b, p] |= free.astype(np.uint8)
    return out


def extract_contact_labels(
    mjm: mujoco.MjModel,
    qpos: np.ndarray,
    obj: ObjectCfg,
    contact_bodies: Sequence[str] = g1.CONTACT_BODIES,
    body_geoms: Mapping[str, Sequence[str]] = g1.CONTACT_GEOMS,
    object_pose: np.ndarray | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    approach: float = DEFAULT_APPROACH,
) -> np.ndarray:
    """(T, len(contact_bodies), len(obj.part_names)) uint8 reference contact labels of a
    trajectory (the rule in the module docstring); arguments as :func:`contact_distances`;
    ``approach`` 0 leaves approaches and releases unlabelled."""
    if threshold <= 0.0:
        raise ContactMimicError(f"contact threshold must be > 0 m, got {threshold}")
    distmax = max(2.0 * threshold, threshold + 0.01)
    dist = contact_distances(mjm, qpos, obj, contact_bodies, body_geoms, object_pose, distmax)
    labels = labels_from_distances(dist, threshold)
    if approach <= 0.0:
        return labels
    origin = origin_distances(mjm, qpos, obj, contact_bodies, object_pose)
    return extend_over_approach(labels, origin, approach)


def conditioning_labels(labels: np.ndarray) -> np.ndarray:
    """(T, nB) uint8 per-body conditioning vector c_{t,b} = max_p c_{t,b,p}."""
    return np.asarray(labels).max(axis=-1).astype(np.uint8)


def contact_counts(labels: np.ndarray, part_names: Sequence[str]) -> dict[str, float]:
    """Part -> mean (over frames) number of bodies touching it."""
    lab = np.asarray(labels)
    if lab.ndim != 3 or lab.shape[2] != len(part_names):
        raise ContactMimicError(
            f"labels must be (T, nB, {len(part_names)} parts), got shape {lab.shape}"
        )
    per_part = lab.sum(axis=1).mean(axis=0)
    return {p: float(v) for p, v in zip(part_names, per_part, strict=True)}


@dataclass(frozen=True)
class ReferenceContactReport:
    """The reference ("Ref") contact numbers of one clip for its target contact."""

    target_parts: tuple[str, ...]
    target_bodies: tuple[str, ...]
    mean_bodies: float
    """Mean over frames of the number of target bodies touching a target part: the "Ref"
    value of the contact-bodies metric."""
    contact_frame_fraction: float
    """Fraction of frames with at least one target contact."""
    per_body: dict[str, float]
    """Target body -> fraction of frames it touches a target part."""
    per_part: dict[str, float]
    """Every part -> mean number of (all contact) bodies touching it (contact_counts)."""
    num_frames: int


def reference_contact_report(
    labels: np.ndarray,
    contact_bodies: Sequence[str],
    part_names: Sequence[str],
    target_parts: Sequence[str],
    target_bodies: Sequence[str] | None = None,
) -> ReferenceContactReport:
    """Reference contact numbers of a labelled clip: how many of ``target_bodies``
    (default all ``contact_bodies``) touch any of ``target_parts`` per frame, on average."""
    lab = np.asarray(labels)
    per_part = contact_counts(lab, part_names)
    if lab.shape[1] != len(contact_bodies):
        raise ContactMimicError(
            f"labels have {lab.shape[1]} bodies but {len(contact_bodies)} contact_bodies given"
        )
    bodies = tuple(contact_bodies) if target_bodies is None else tuple(target_bodies)
    if not target_parts or any(p not in part_names for p in target_parts):
        raise ContactMimicError(
            f"target_parts {tuple(target_parts)} must be a non-empty subset of {tuple(part_names)}"
        )
    if any(b not in contact_bodies for b in bodies):
        raise ContactMimicError(f"target_bodies {bodies} must be a subset of contact_bodies")
    p_idx = [list(part_names).index(p) for p in target_parts]
    b_idx = [list(contact_bodies).index(b) for b in bodies]
    touch = lab[:, b_idx][:, :, p_idx].max(axis=-1)  # (T, nTargetBodies)
    return ReferenceContactReport(
        target_parts=tuple(target_parts),
        target_bodies=bodies,
        mean_bodies=float(touch.sum(axis=1).mean()),
        contact_frame_fraction=float((touch.sum(axis=1) > 0).mean()),
        per_body={b: float(v) for b, v in zip(bodies, touch.mean(axis=0), strict=True)},
        per_part=per_part,
        num_frames=int(lab.shape[0]),
    )
