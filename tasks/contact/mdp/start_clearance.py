"""Episode starts clear of the objects: the robot of a reset world is moved out of any
object its noisy start state put it into, before the first physics step.

A reset puts the robot at a reference frame plus root and joint noise (±0.35 rad per joint
in the contact tasks). Where the reference is at an object (a seated frame) the noise
swings thighs, shins or hands into it, and the first physics step pushes them out with
kilonewtons: the robot is thrown, and the episode teaches nothing else. Here, after the
state and the objects are written, the overlap is resolved the way the physics would
resolve it, along the contact normals, but as a displacement instead of a blow:

1. the geom poses of the new state (one kinematics pass) and mujoco-warp's own collision
   detection on them: the contacts the first physics step would start from, each with its
   signed distance (< 0: penetration) and normal;
2. ``passes`` times: every reset world whose robot geoms penetrate an object geom moves
   its robot, as one rigid body (the root), by the translation that separates those
   contacts: each wants (depth + ``margin_m``) along its normal from the object to the
   robot, and per axis the translation takes the largest such component each way (their
   sum where contacts push both ways). It never moves the robot down (the floor is
   there): a contact that wants that is left to the fallback. For one flat contact, e.g.
   a thigh in a seat, one pass separates it exactly. The robot's geoms are moved with the
   root (a free-joint translation moves every geom of the robot by it), so the next
   detection needs no kinematics pass;
3. a last detection: a reset world whose robot still penetrates an object starts on the
   noiseless reference state of its frame instead (the retargeted reference keeps the
   robot clear of the object).

The contact buffer is put back as the physics step left it once the clearance is done, so
whatever reads it after a step (the step's contacts and their forces) sees the step's
contacts, not the clearance's. Fixed shapes and a fixed number of passes, boolean world
masks, no host synchronisation: the whole of it is part of the env step's CUDA graph.
Worlds outside the mask keep their state; their contacts are detected again but left alone.
Parked (removed) objects are out of reach and so never move anything. How far each
episode's start was moved and whether it fell back to the reference are logged with the
command's metrics (``start_shift_m``, ``start_on_reference``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from contactmimic.errors import ContactMimicError

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.sim.object_view import ObjectView
    from contactmimic.sim.robot import RobotView
    from contactmimic.sim.simulator import Simulator


@dataclass
class StartClearanceCfg:
    """``StartClearance``: how reset worlds are cleared of the objects."""

    enabled: bool = True
    """Clear the starts (off: the noisy start is simulated as drawn)."""
    passes: int = 2
    """Detect-and-move passes before the last check (each one collision detection)."""
    margin_m: float = 0.005
    """Clearance added along each contact normal (m): a separated contact ends this far
    apart."""

    def validate(self) -> None:
        if self.passes < 0:
            raise ContactMimicError(
                f"StartClearanceCfg.passes is {self.passes}; give 0 or more")
        if self.margin_m < 0.0:
            raise ContactMimicError(
                f"StartClearanceCfg.margin_m is {self.margin_m}; give a clearance >= 0 (m)")


class StartClearance:
    """Moves reset worlds' robots out of the scene's objects (see the module docstring)."""

    def __init__(self, cfg: StartClearanceCfg, sim: Simulator, robot: RobotView,
                 objects: Sequence[ObjectView]) -> None:
        cfg.validate()
        self.cfg = cfg
        self.sim = sim
        self.robot = robot
        m = sim.mj_model
        dev = sim.device
        root_of_geom = torch.as_tensor(m.body_rootid[m.geom_bodyid], device=dev)
        self.robot_geom = root_of_geom == robot.root_body_id
        """(ngeom,) bool: the geom is the robot's."""
        object_roots = torch.tensor([int(m.body_rootid[o.body_id]) for o in objects],
                                    device=dev, dtype=root_of_geom.dtype)
        self.object_geom = torch.isin(root_of_geom, object_roots)
        """(ngeom,) bool: the geom is one of the objects'."""
        self._robot_geom_weight = self.robot_geom.float()[None, :, None]
        self._contact_index = torch.arange(sim.naconmax, device=dev)
        self._buffer = (sim.nacon, sim.contact_geom, sim.contact_worldid, sim.contact_dist,
                        sim.contact_frame)
        """What a reader of the contact buffer sees after a step (the step's contacts, whose
        forces ``contact_force_w`` holds): kept aside while the clearance detects its own."""
        self._kept = tuple(torch.empty_like(t) for t in self._buffer)
        n = sim.num_worlds
        self.shift_m = torch.zeros(n, device=dev)
        """(N,) how far (m) the last reset of each world moved its robot out of the objects
        (0 where it fell back to the reference)."""
        self.on_reference = torch.zeros(n, device=dev)
        """(N,) 1 where the last reset fell back to the noiseless reference state."""

    # ------------------------------------------------------------------ contacts
    def _robot_object_contacts(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per entry of the contact buffer: penetration depth (m; 0 for none and for an
        entry that is not a live robot-object contact), unit normal from the object to the
        robot (3,), and world."""
        sim = self.sim
        geom = sim.contact_geom.long().clamp(min=0).view(-1)  # past nacon: any valid id
        robot = self.robot_geom.index_select(0, geom).view(-1, 2)
        obj = self.object_geom.index_select(0, geom).view(-1, 2)
        robot_first = robot[:, 0] & obj[:, 1]
        robot_second = obj[:, 0] & robot[:, 1]
        live = self._contact_index < sim.nacon
        pair = live & (robot_first | robot_second)
        depth = torch.where(pair, (-sim.contact_dist).clamp(min=0.0), 0.0)
        normal = sim.contact_frame[:, 0]  # from geom 0 to geom 1
        normal = torch.where(robot_second[:, None], normal, -normal)
        world = sim.contact_worldid.long().clamp(0, sim.num_worlds - 1)
        return depth, normal, world

    def penetrating(self) -> torch.Tensor:
        """(N,) bool: a robot geom penetrates an object geom in the contact buffer as it is
        (after ``Simulator.detect_contacts``)."""
        depth, _, world = self._robot_object_contacts()
        deepest = torch.zeros(self.sim.num_worlds, device=depth.device)
        return deepest.scatter_reduce_(0, world, depth, reduce="amax") > 0.0

    def separating_shift(self) -> torch.Tensor:
        """(N, 3) the translation of each world's robot that separates its robot-object
        contacts in the buffer (zero without one): per axis the largest component each way
        of (depth + margin) x normal over its penetrating contacts, never down."""
        depth, normal, world = self._robot_object_contacts()
        want = torch.where((depth > 0.0)[:, None], (depth + self.cfg.margin_m)[:, None] * normal,
                           0.0)
        n = self.sim.num_worlds
        index = world[:, None].expand(-1, 3)
        up = torch.zeros(n, 3, device=want.device).scatter_reduce_(
            0, index, want.clamp(min=0.0), reduce="amax")
        down = torch.zeros(n, 3, device=want.device).scatter_reduce_(
            0, index, want.clamp(max=0.0), reduce="amin")
        shift = up + down
        shift[:, 2].clamp_(min=0.0)
        return shift

    # ------------------------------------------------------------------ clearing
    def separate(self, env_mask: torch.Tensor) -> torch.Tensor:
        """Move the robots of the worlds in ``env_mask`` out of the objects (``passes``
        passes), detect once more and return (N,) bool: still penetrating (in the mask).
        Kinematics are stale afterwards (only the robot's geom poses were moved with the
        root): the caller refreshes them (the env does after a reset)."""
        sim = self.sim
        a = self.robot.root_qpos_adr
        for kept, live in zip(self._kept, self._buffer, strict=True):
            kept.copy_(live)
        sim.pose_kinematics()
        total = torch.zeros(sim.num_worlds, 3, device=sim.device)
        for _ in range(self.cfg.passes):
            sim.detect_contacts()
            shift = torch.where(env_mask[:, None], self.separating_shift(), 0.0)
            sim.qpos[:, a : a + 3] += shift
            sim.geom_xpos.add_(shift[:, None] * self._robot_geom_weight)
            total += shift
        sim.detect_contacts()
        self.shift_m.copy_(torch.where(env_mask, total.norm(dim=-1), self.shift_m))
        still = env_mask & self.penetrating()
        for kept, live in zip(self._kept, self._buffer, strict=True):
            live.copy_(kept)  # the buffer describes the step's contacts again
        return still

    def apply(self, env_mask: torch.Tensor,
              write_reference: Callable[[torch.Tensor], None]) -> None:
        """Clear the starts of the worlds in ``env_mask``: move them out of the objects,
        and put those still penetrating on the noiseless reference (``write_reference(mask)``
        writes it). On the CPU a step with no world to clear skips the detection (a host
        read is cheap there, and a collision pass of every world is not); on a card the
        whole clearance runs every step, inside the step's CUDA graph."""
        if self.sim.device.type == "cpu" and not bool(env_mask.any()):
            return
        still = self.separate(env_mask)
        write_reference(still)
        self.on_reference.copy_(torch.where(env_mask, still.float(), self.on_reference))
        self.shift_m.masked_fill_(still, 0.0)


def start_clearance_of(cfg: StartClearanceCfg, env: ManagerBasedRLEnv,
                       metrics: dict[str, torch.Tensor]) -> StartClearance | None:
    """The env's start clearance over all of its scene's objects (None when ``cfg`` is
    off), its per-episode values added to the command's ``metrics``."""
    if not cfg.enabled:
        return None
    clearance = StartClearance(cfg, env.sim, env.robot, tuple(env.scene.objects.values()))
    metrics["start_shift_m"] = clearance.shift_m
    metrics["start_on_reference"] = clearance.on_reference
    return clearance
