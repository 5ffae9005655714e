"""Objects in the MuJoCo scene: a scene editor that adds an :class:`ObjectCfg` to the spec,
and lookups (geom ids per part, mocap id, free-joint address) in the compiled model.

Model layout of an object named ``N``:

* one body ``N``, a child of the world body, at ``obj.pos``/``obj.quat``;
* fixed objects: ``N`` is a **mocap body** (no joint). It never moves under physics and
  does not collide with the floor or other static geoms; move or park it per world by
  writing ``mocap_pos``/``mocap_quat`` (index :func:`object_mocap_id`);
* free objects: ``N`` has a free joint ``N/free`` (7 qpos: position, quaternion w,x,y,z;
  address :func:`object_qpos_adr`); all its geoms share one density so that the body's mass
  is ``obj.mass``; the inertia follows from the geoms;
* geoms ``N/<part>/<i>`` (i = index in the part), contype 1 / conaffinity 1 (they collide
  with the robot, the floor and each other), condim 3, friction
  ``(obj.friction, 0.005, 0.0001)``, group 0 (visible), one colour per part.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.objects.parts import GeomType, ObjectCfg, Vec3, as_quat, as_vec3
from contactmimic.objects.spec_editor import ENV_CONAFFINITY, ENV_CONTYPE, SpecEditor

PARK_POS: Vec3 = (0.0, 0.0, -10.0)
"""Where a removed *fixed* (mocap) object is parked: out of reach, 10 m under the floor
(mocap geoms do not collide with the floor)."""
PARK_FREE_OFFSET: Vec3 = (100.0, 0.0, 0.0)
"""A removed *free* object is parked this far from its initial pose, resting on the floor
out of reach (under the floor it would be shot up by the floor contact)."""

PART_COLORS: tuple[tuple[float, float, float, float], ...] = (
    (0.80, 0.52, 0.25, 1.0),  # wood brown
    (0.25, 0.55, 0.85, 1.0),  # blue
    (0.45, 0.45, 0.50, 1.0),  # grey
    (0.35, 0.70, 0.35, 1.0),  # green
    (0.85, 0.35, 0.35, 1.0),  # red
    (0.75, 0.70, 0.30, 1.0),  # yellow
)
"""Colour of part i (cycled)."""

_MJ_TYPE: dict[GeomType, mujoco.mjtGeom] = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


def geom_name(obj: ObjectCfg, part: str, index: int) -> str:
    """Name of geom ``index`` of ``part`` in the model."""
    return f"{obj.name}/{part}/{index}"


def free_joint_name(obj: ObjectCfg) -> str:
    return f"{obj.name}/free"


def object_editor(
    obj: ObjectCfg,
    pos: Sequence[float] | None = None,
    quat: Sequence[float] | None = None,
) -> SpecEditor:
    """A scene editor adding ``obj`` (see the module docstring for the layout).

    ``pos``/``quat`` override the pose the body is compiled at (e.g. ``PARK_POS`` to start
    it parked); default ``obj.pos``/``obj.quat``.
    """
    body_pos = as_vec3(obj.pos if pos is None else pos, "object pos")
    body_quat = as_quat(obj.quat if quat is None else quat, "object quat")
    density = obj.mass / obj.volume if not obj.fixed else 1000.0

    def edit(spec: mujoco.MjSpec) -> None:
        if spec.body(obj.name) is not None:
            raise ContactMimicError(
                f"the scene already has a body named '{obj.name}'; give each object a unique name"
            )
        body = spec.worldbody.add_body(
            name=obj.name, pos=list(body_pos), quat=list(body_quat), mocap=obj.fixed
        )
        if not obj.fixed:
            body.add_freejoint(name=free_joint_name(obj))
        for k, (part, geoms) in enumerate(obj.parts.items()):
            rgba = list(PART_COLORS[k % len(PART_COLORS)])
            for i, g in enumerate(geoms):
                body.add_geom(
                    name=geom_name(obj, part, i),
                    type=_MJ_TYPE[g.type],
                    size=list(g.padded_size),
                    pos=list(g.pos),
                    quat=list(g.quat),
                    friction=[obj.friction, 0.005, 0.0001],
                    contype=ENV_CONTYPE,
                    conaffinity=ENV_CONAFFINITY,
                    condim=3,
                    group=0,
                    rgba=rgba,
                    density=density,
                )

    return edit


def pressed_twin_editor(obj: ObjectCfg, parts: Sequence[str], depth: float) -> SpecEditor:
    """A scene editor giving every geom of ``parts`` of ``obj`` (added first by
    ``object_editor``) a twin ``<geom>/pressed``: the same primitive shrunk by ``depth``,
    colliding with nothing, on the object's body. Retargeting keeps the task contacts off
    the twins (``RetargetCfg.pressed_pairs``), so they rest ``depth`` deeper on the part."""
    unknown = [p for p in parts if p not in obj.parts]
    if unknown:
        raise ContactMimicError(f"object '{obj.name}' has no part(s) {unknown}")

    def edit(spec: mujoco.MjSpec) -> None:
        body = spec.body(obj.name)
        if body is None:
            raise ContactMimicError(f"add object '{obj.name}' (object_editor) before its twins")
        for part in parts:
            for i, g in enumerate(obj.parts[part]):
                twin = g.shrunk(depth)
                body.add_geom(name=geom_name(obj, part, i) + "/pressed", type=_MJ_TYPE[g.type],
                              size=list(twin.padded_size), pos=list(g.pos), quat=list(g.quat),
                              contype=0, conaffinity=0, group=5, mass=0.0)

    return edit


def park_pos(obj: ObjectCfg) -> Vec3:
    """Where to put ``obj`` to take it out of the scene (removal augmentation): PARK_POS
    for fixed objects, ``obj.pos + PARK_FREE_OFFSET`` for free ones (keep ``obj.quat``)."""
    if obj.fixed:
        return PARK_POS
    return (
        obj.pos[0] + PARK_FREE_OFFSET[0],
        obj.pos[1] + PARK_FREE_OFFSET[1],
        obj.pos[2] + PARK_FREE_OFFSET[2],
    )


def object_body_id(mjm: mujoco.MjModel, obj: ObjectCfg) -> int:
    bid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, obj.name)
    if bid < 0:
        raise ContactMimicError(
            f"object '{obj.name}' is not in the model; put it in SceneCfg.objects (or add "
            "object_editor(obj) to SceneCfg.editors for a bare model)"
        )
    return int(bid)


def object_mocap_id(mjm: mujoco.MjModel, obj: ObjectCfg) -> int:
    """Row of ``mocap_pos``/``mocap_quat`` of a fixed object."""
    mid = int(mjm.body_mocapid[object_body_id(mjm, obj)])
    if mid < 0:
        raise ContactMimicError(f"object '{obj.name}' is not a mocap body (it is free)")
    return mid


def object_qpos_adr(mjm: mujoco.MjModel, obj: ObjectCfg) -> int:
    """First qpos index of a free object's free joint (7 values: pos, quat wxyz)."""
    jid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, free_joint_name(obj))
    if jid < 0:
        raise ContactMimicError(
            f"object '{obj.name}' has no free joint '{free_joint_name(obj)}' (is it fixed?)"
        )
    return int(mjm.jnt_qposadr[jid])


def part_geom_ids(mjm: mujoco.MjModel, obj: ObjectCfg) -> dict[str, tuple[int, ...]]:
    """Part name -> its geom ids in the model, in definition order."""
    out: dict[str, tuple[int, ...]] = {}
    for part, geoms in obj.parts.items():
        ids = []
        for i in range(len(geoms)):
            gid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, geom_name(obj, part, i))
            if gid < 0:
                raise ContactMimicError(
                    f"geom '{geom_name(obj, part, i)}' is not in the model; compile the scene "
                    f"with object_editor() of this very ObjectCfg"
                )
            ids.append(int(gid))
        out[part] = tuple(ids)
    return out


def geom_part_map(mjm: mujoco.MjModel, obj: ObjectCfg) -> dict[int, str]:
    """Geom id -> part name, for every geom of ``obj``."""
    return {gid: part for part, ids in part_geom_ids(mjm, obj).items() for gid in ids}


def set_object_pose(
    mjm: mujoco.MjModel,
    data: mujoco.MjData,
    obj: ObjectCfg,
    pos: Sequence[float] | np.ndarray,
    quat: Sequence[float] | np.ndarray,
) -> None:
    """Write the world pose of ``obj`` into host ``data`` (mocap pose or free-joint qpos).
    Call ``mj_kinematics``/``mj_forward`` afterwards."""
    p = np.asarray(as_vec3(pos, "object pos"))
    q = np.asarray(as_quat(quat, "object quat"))
    if obj.fixed:
        mid = object_mocap_id(mjm, obj)
        data.mocap_pos[mid] = p
        data.mocap_quat[mid] = q
    else:
        adr = object_qpos_adr(mjm, obj)
        data.qpos[adr : adr + 3] = p
        data.qpos[adr + 3 : adr + 7] = q
