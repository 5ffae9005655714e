"""Scene queries of the whole-body IK (``retarget.ik``): the model from an MjModel, MjSpec
or SceneCfg, the collision geoms of robot bodies and objects, and the per-frame poses of
moving object bodies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError

if TYPE_CHECKING:
    from contactmimic.objects.parts import ObjectCfg
    from contactmimic.sim.scene import SceneCfg


def _as_model(scene: mujoco.MjModel | mujoco.MjSpec | SceneCfg) -> mujoco.MjModel:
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


def object_geom_ids(model: mujoco.MjModel, obj: str | ObjectCfg) -> list[int]:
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
