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

The per-world translation and the "still penetrating" test are warp kernels over the live
robot-object contacts (``sim/contact_kernels.py``): their work follows the contacts
detected, not the buffer's capacity. The live part of the contact buffer is put back as the
physics step left it once the clearance is done, so whatever reads it after a step (the
step's contacts and their forces) sees the step's contacts, not the clearance's.

The whole clearance (the kinematics pass, the ``passes + 1`` collision passes and the
kernels) is one launch of warp work (``Simulator.launch``: a cached warp graph on a card, or
part of the env step's captured graph), its torch bookkeeping (the masked metrics, the
fallback's reference write) around it. On the CPU a step where no world resets skips it by
a host read of the mask (cheap there). On a card it runs every step, its masks keeping the
worlds that do not reset as they are: a skip there would need either a host read of the
mask (a synchronisation every step) or a conditional graph node (``wp.capture_if``) around
the launch, and mujoco-warp's collision (4.0) allocates its context and convex-collision
scratch on every call (21 arrays in the contact scenes), which CUDA does not allow inside a
conditional node's body (no memory nodes there; mujoco-warp keeps its own conditional loops
free of allocations for the same reason). Nor would a skip pay at a card's scale: an
episode lasts at most 750 control steps (15 s at 50 Hz), so 4096 worlds reset at least 5.5
times a step on average once their episodes are spread out, and a step without a reset
comes about e^-5.5, 0.4% of the time, or less (failures end episodes sooner). What the card
saves over the torch form is the work over the buffer's capacity: the kernels scale with
the live contacts, and the buffer is kept aside and put back for the live entries only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from contactmimic.errors import ContactMimicError
from contactmimic.sim import contact_kernels as k

if TYPE_CHECKING:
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
        root_of_geom = m.body_rootid[m.geom_bodyid]
        object_roots = [int(m.body_rootid[o.body_id]) for o in objects]
        robot_geom = root_of_geom == robot.root_body_id
        side = np.where(robot_geom, k.ROBOT, np.where(np.isin(root_of_geom, object_roots),
                                                      k.OBJECT, 0))
        n = sim.num_worlds
        d = sim.wp_data
        with wp.ScopedDevice(sim.wp_device):
            self._side = wp.array(side.astype(np.int32), dtype=wp.int32)
            """(ngeom,) robot, object or neither (``contact_kernels``)."""
            self._robot_weight = wp.array(robot_geom.astype(np.float32), dtype=wp.float32)
            self._mask = wp.zeros(n, dtype=wp.bool)
            """The worlds being cleared (a persistent copy: graphs read it by address)."""
            self._up = wp.zeros((n, 3), dtype=wp.float32)
            self._down = wp.zeros((n, 3), dtype=wp.float32)
            self._total = wp.zeros((n, 3), dtype=wp.float32)
            self._penetrating = wp.zeros(n, dtype=wp.int32)
            c = d.contact
            self._buffer = (d.nacon, c.geom, c.worldid, c.dist, c.frame)
            """What a reader of the contact buffer sees after a step (the step's contacts,
            whose forces ``contact_force_w`` holds): kept aside while the clearance detects
            its own."""
            self._kept = tuple(wp.empty_like(a) for a in self._buffer)
        self.use_host_detection = True
        """With MuJoCo's C physics, detect with it (``host_detection``); False: always
        mujoco-warp's collision."""
        self._mask_t = wp.to_torch(self._mask)
        self._total_t = wp.to_torch(self._total)
        self._penetrating_t = wp.to_torch(self._penetrating)
        dev = sim.device
        self.shift_m = torch.zeros(n, device=dev)
        """(N,) how far (m) the last reset of each world moved its robot out of the objects
        (0 where it fell back to the reference)."""
        self.on_reference = torch.zeros(n, device=dev)
        """(N,) 1 where the last reset fell back to the noiseless reference state."""

    # ------------------------------------------------------------------ warp work
    def _contacts(self) -> list[object]:
        d = self.sim.wp_data
        c = d.contact
        return [d.nacon, c.geom, c.worldid, c.dist, c.frame, self._side, self.sim.num_worlds]

    def _flag_penetrating(self) -> None:
        self._penetrating.zero_()
        wp.launch(k.flag_penetrating, dim=self.sim.naconmax,
                  inputs=[*self._contacts(), self._penetrating])

    @property
    def host_detection(self) -> bool:
        """Whether the contacts of the worlds being cleared come from MuJoCo's C library
        (the CPU engine's own ``MjData``, ``MujocoPhysics.detect_contacts``: only those
        worlds, in microseconds each) instead of mujoco-warp's collision over every world,
        whose per-call setup on warp's CPU device costs ~15 ms. The two detectors agree
        within the engines' parity (docs/architecture.md), not bit for bit."""
        return self.sim.host_physics is not None and self.use_host_detection

    def _detect(self) -> None:
        """The contact buffer of the current pose (qpos, and the robot geoms moved with it)."""
        sim = self.sim
        if self.host_detection:
            assert sim.host_physics is not None
            sim.host_physics.detect_contacts(self._mask_t)
        else:
            mjw.collision(sim.wp_model, sim.wp_data)

    def _move_out(self) -> None:
        """One pass: detect, and move the masked worlds' robots by their separating
        shift."""
        sim = self.sim
        self._detect()
        self._up.zero_()
        self._down.zero_()
        wp.launch(k.separating_bounds, dim=sim.naconmax,
                  inputs=[*self._contacts(), float(self.cfg.margin_m), self._up, self._down])
        d = sim.wp_data
        wp.launch(k.move_robots, dim=(sim.num_worlds, sim.mj_model.ngeom),
                  inputs=[self._up, self._down, self._mask, self._robot_weight,
                          self.robot.root_qpos_adr, d.qpos, d.geom_xpos, self._total])

    def _clear(self) -> None:
        """The clearance of the worlds in ``_mask``, warp work only: keep the step's
        contacts, pose, ``passes`` moves, the last detection and its penetration flags, the
        step's contacts back."""
        sim = self.sim
        wp.launch(k.copy_live_contacts, dim=sim.naconmax, inputs=[*self._buffer, *self._kept])
        if not self.host_detection:  # the host detector poses each world itself
            mjw.kinematics(sim.wp_model, sim.wp_data)
        self._total.zero_()
        for _ in range(self.cfg.passes):
            self._move_out()
        self._detect()
        self._flag_penetrating()
        wp.launch(k.copy_live_contacts, dim=sim.naconmax, inputs=[*self._kept, *self._buffer])

    # ------------------------------------------------------------------ torch side
    def penetrating(self) -> torch.Tensor:
        """(N,) bool: a robot geom penetrates an object geom in the contact buffer as it is
        (after ``Simulator.detect_contacts``)."""
        self.sim.launch("start_clearance_penetrating", self._flag_penetrating)
        return self._penetrating_t > 0

    def separate(self, env_mask: torch.Tensor) -> torch.Tensor:
        """Move the robots of the worlds in ``env_mask`` out of the objects (``passes``
        passes), detect once more and return (N,) bool: still penetrating (in the mask).
        Kinematics are stale afterwards (only the robot's geom poses were moved with the
        root): the caller refreshes them (the env does after a reset)."""
        self._mask_t.copy_(env_mask)
        self.sim.launch("start_clearance", self._clear)
        torch.where(self._mask_t, self._total_t.norm(dim=-1), self.shift_m, out=self.shift_m)
        return self._mask_t & (self._penetrating_t > 0)

    def apply(self, env_mask: torch.Tensor,
              write_reference: Callable[[torch.Tensor], None]) -> None:
        """Clear the starts of the worlds in ``env_mask``: move them out of the objects,
        and put those still penetrating on the noiseless reference (``write_reference(mask)``
        writes it). On the CPU a step with no world to clear returns at once (a host read is
        cheap there); on a card the whole clearance runs every step, inside the step's CUDA
        graph (see the module docstring)."""
        if self.sim.device.type == "cpu" and not bool(env_mask.any()):
            return
        still = self.separate(env_mask)
        if self.sim.device.type != "cpu" or bool(still.any()):  # the CPU skips an empty write
            write_reference(still)
        torch.where(env_mask, still.float(), self.on_reference, out=self.on_reference)
        self.shift_m.masked_fill_(still, 0.0)
