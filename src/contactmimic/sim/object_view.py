"""An object of the scene as an entity, like ``RobotView`` for the robot: its pose (read,
and masked per-world writes), parking for removal, and its contacts with the robot
(a ``ContactArray``: |F|(b, p) from the contact reduction, c(b, p), d(b, p)), batched on
device.

d(b, p) comes in two kinds. ``origin`` (the paper's, section 3.1, and the contact reward's
default) is the distance of the origin of body b from the surface of part p, 0 inside it:
the analytic part distance (``objects/distance.py``) of the contact bodies' positions, a
few tensor ops computed when read. ``geometry`` is the gap between b's collision geoms and
p's primitives (``sim/body_part_distance.py``, the distance the reference labels use): a
warp kernel that runs after every kinematics pass once something has asked for it.

The env builds one per object of ``SceneCfg.objects`` once the scene is compiled
(``env.scene["<name>"]``); commands and terms read and move the object only through it,
never through simulator addresses. Writes are ``torch.where`` over a boolean world mask
into the simulator's persistent arrays, so they need no host sync and can be captured in
a CUDA graph.

Contact axes: rows are the robot's contact bodies (``RobotCfg.contact_bodies``), columns
the object's parts in definition order; ``sim/entities.py::SceneContacts`` lays the objects
of a scene side by side and checks a clip's label axes against them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.objects.distance import build_part_geometry
from contactmimic.objects.mjcf import (
    free_joint_name,
    object_body_id,
    object_mocap_id,
    object_qpos_adr,
    park_pos,
)
from contactmimic.objects.parts import ObjectCfg
from contactmimic.sim.body_part_distance import BodyPartDistance
from contactmimic.sim.contact_array import DISTANCE_KINDS, ContactArray, DistanceKind
from contactmimic.sim.contact_reduction import GeomPairForceReducer
from contactmimic.sim.object_contacts import object_slot_name
from contactmimic.sim.simulator import Simulator


class ObjectView(ContactArray):
    """One object of the scene across worlds: fixed objects are mocap bodies (pose in
    ``mocap_pos``/``mocap_quat``), free ones have a free joint (pose in ``qpos``, velocity
    in ``qvel``). Its contact arrays (``force``, ``in_contact``, ``impulse``,
    ``distance``) have the columns of its parts."""

    def __init__(
        self,
        sim: Simulator,
        forces: GeomPairForceReducer,
        obj: ObjectCfg,
        contact_bodies: Sequence[str],
        body_geoms: Mapping[str, Sequence[str]],
    ) -> None:
        m = sim.mj_model
        self.sim = sim
        self.cfg = obj
        self.name = obj.name
        self.fixed = obj.fixed
        self.part_names = tuple(obj.part_names)
        self.body_id = object_body_id(m, obj)
        self._mocap = object_mocap_id(m, obj) if obj.fixed else -1
        self._qadr = -1 if obj.fixed else object_qpos_adr(m, obj)
        self._dadr = -1 if obj.fixed else int(m.jnt_dofadr[m.joint(free_joint_name(obj)).id])
        dev = sim.device
        self.default_pose = torch.tensor([*obj.pos, *obj.quat], device=dev)
        """(7,) the pose the object is compiled at (position, quaternion w, x, y, z)."""
        self.park_pose = torch.tensor([*park_pos(obj), *obj.quat], device=dev)
        """(7,) where a removed object goes: out of reach (``objects.mjcf.park_pos``)."""

        names = [object_slot_name(obj, b, p) for b in contact_bodies for p in self.part_names]
        slots = forces.slot_indices(names).view(len(contact_bodies), len(self.part_names))
        body_ids = torch.tensor([m.body(b).id for b in contact_bodies], device=dev)
        super().__init__(forces, slots, contact_bodies, body_ids, (self._part_distance,))
        self._body_geoms = body_geoms
        self._geometry_distance: BodyPartDistance | None = None
        self._parts = build_part_geometry(obj, device=dev)

    # ------------------------------------------------------------------ pose
    @property
    def pos_w(self) -> torch.Tensor:
        """(N, 3) world position of the object's body (a view of the simulator state)."""
        if self.fixed:
            return self.sim.mocap_pos[:, self._mocap]
        return self.sim.qpos[:, self._qadr : self._qadr + 3]

    @property
    def quat_w(self) -> torch.Tensor:
        """(N, 4) world orientation (w, x, y, z) of the object's body."""
        if self.fixed:
            return self.sim.mocap_quat[:, self._mocap]
        return self.sim.qpos[:, self._qadr + 3 : self._qadr + 7]

    @property
    def pose_w(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self.pos_w, self.quat_w

    def write_pose(self, env_mask: torch.Tensor, pose: torch.Tensor) -> None:
        """Put the object of the worlds in ``env_mask`` (bool, (N,)) at ``pose`` ((N, 7) or
        (7,): position, quaternion w, x, y, z), at rest; the other worlds keep theirs.
        Kinematics are stale until the next kinematics pass (the env's
        ``refresh_after_state_write``)."""
        pose = pose.expand(self.sim.num_worlds, 7)
        m = env_mask[:, None]
        sim = self.sim
        if self.fixed:
            k = self._mocap
            mocap_pos, mocap_quat = sim.mocap_pos[:, k], sim.mocap_quat[:, k]
            torch.where(m, pose[:, :3], mocap_pos, out=mocap_pos)
            torch.where(m, pose[:, 3:], mocap_quat, out=mocap_quat)
        else:
            a, d = self._qadr, self._dadr
            qpos = sim.qpos[:, a : a + 7]
            torch.where(m, pose, qpos, out=qpos)
            sim.qvel[:, d : d + 6].masked_fill_(m, 0.0)

    def write_pose_or_park(
        self, env_mask: torch.Tensor, pose: torch.Tensor, parked: torch.Tensor
    ) -> None:
        """``write_pose`` with ``pose`` where ``parked`` (bool, (N,)) is false and the park
        pose where it is true (the removal augmentation: no model rebuild)."""
        pose = torch.where(parked[:, None], self.park_pose.expand_as(pose), pose)
        self.write_pose(env_mask, pose)

    def park(self, env_mask: torch.Tensor) -> None:
        """Move the object of the worlds in ``env_mask`` out of reach."""
        self.write_pose(env_mask, self.park_pose)

    # ------------------------------------------------------------------ distance
    def _part_distance(self, kind: DistanceKind) -> torch.Tensor:
        """(N, B, P) d(b, p) of this object's parts (``ContactArray.distance``)."""
        if kind == "origin":
            sim = self.sim
            points = sim.xpos[:, self.contact_body_ids]  # (N, B, 3)
            pos = sim.xpos[:, self.body_id, None]
            quat = sim.xquat[:, self.body_id, None]
            return self._parts.distance(points, pos, quat).clamp(min=0.0)
        if kind == "geometry":
            if self._geometry_distance is None:
                dist = BodyPartDistance(self.sim, self.cfg, self.contact_bodies, self._body_geoms)
                dist.compute()
                self.sim.add_kinematics_hook(dist.compute)
                self._geometry_distance = dist
            return self._geometry_distance.value
        raise ContactMimicError(
            f"unknown distance kind '{kind}'; use one of {', '.join(DISTANCE_KINDS)}")
