"""N-world mujoco-warp simulation with zero-copy torch views of its state.

One code path serves warp's CUDA and CPU devices. On CUDA the ``decimation`` physics
substeps of a control step are captured once as a CUDA graph and replayed on torch's
current stream, so torch writes (actions, resets) and the physics stay ordered without
host synchronisation.

On the CPU the substeps run on MuJoCo's C library by default (``SimCfg.physics``,
``sim/mujoco_physics.py``); the mujoco-warp data stays the buffers everything reads.

Contact forces, when a scene asks for them (``enable_contact_forces``), are computed once
per control step after the last substep, inside the same (captured) function: the 6D
world-frame force of every contact in mujoco-warp's contact buffer, read by torch reducers
(``sim/contact_reduction.py``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from contactmimic.errors import ContactMimicError, SimulationBufferOverflowError
from contactmimic.sim.divergence import DivergenceGuard
from contactmimic.sim.model_fields import ModelFieldGuard
from contactmimic.sim.mujoco_physics import MujocoPhysics, default_threads
from contactmimic.sim.physics_choice import check_physics
from contactmimic.sim.sim_cfg import SimCfg, estimate_buffers, resolve_device

__all__ = ["SimCfg", "Simulator", "estimate_buffers", "resolve_device"]

# Overflow bits that mean contacts or constraints were dropped (solver iteration limits are
# not losses and are left out on purpose), each with the buffer setting that holds them.
_CONTACTS = "SimCfg.contacts_per_world (cm-train --contacts-per-world N)"
_CONSTRAINTS = "SimCfg.constraints_per_world (cm-train --constraints-per-world N)"
_LOSSY_OVERFLOWS = {
    int(mjw.OverflowType.NEFC): ("constraint rows (njmax)", _CONSTRAINTS),
    int(mjw.OverflowType.NJMAX_NNZ): ("constraint Jacobian non-zeros (njmax_nnz)", _CONSTRAINTS),
    int(mjw.OverflowType.BROADPHASE): ("broadphase contact candidates (naconmax)", _CONTACTS),
    int(mjw.OverflowType.NARROWPHASE): ("contacts (naconmax)", _CONTACTS),
    int(mjw.OverflowType.CCD): ("CCD contacts (naccdmax)", _CONTACTS),
    int(mjw.OverflowType.CONTACT_MATCH): ("contact sensor matches", _CONTACTS),
}


class Simulator:
    """Owns the mujoco-warp model and data for ``num_worlds`` worlds."""

    def __init__(self, mjm: mujoco.MjModel, num_worlds: int, device: str, cfg: SimCfg) -> None:
        self.cfg = cfg
        self.mj_model = mjm
        self.mj_data = mujoco.MjData(mjm)
        self.num_worlds = num_worlds
        self.device = torch.device(device)
        self.wp_device = wp.get_device("cpu" if device == "cpu" else device)
        self.physics_dt = float(mjm.opt.timestep)
        self.control_dt = self.physics_dt * cfg.decimation

        auto_contacts, auto_constraints = estimate_buffers(mjm)
        self.contacts_per_world = cfg.contacts_per_world or auto_contacts
        self.constraints_per_world = cfg.constraints_per_world or auto_constraints
        if mjm.nkey > 0:
            mujoco.mj_resetDataKeyframe(mjm, self.mj_data, 0)
        mujoco.mj_forward(mjm, self.mj_data)
        if (
            self.mj_data.ncon > self.contacts_per_world
            or self.mj_data.nefc > self.constraints_per_world
        ):  # put_data would raise a bare ValueError
            raise SimulationBufferOverflowError(
                f"mujoco-warp buffer overflow: the initial state has {self.mj_data.ncon} "
                f"contacts and {self.mj_data.nefc} constraint rows but the buffers hold "
                f"{self.contacts_per_world} contacts and {self.constraints_per_world} "
                f"constraint rows per world; raise {_CONTACTS} / {_CONSTRAINTS} and rerun"
            )

        self.physics = check_physics(cfg.physics, device)
        """The engine running the substeps ("mujoco" or "mujoco-warp")."""
        with wp.ScopedDevice(self.wp_device):
            batch = {name: num_worlds for name in cfg.per_world_fields}
            self.per_world_fields = tuple(batch)
            self.wp_model = mjw.put_model(mjm, batch_sizes=batch or None)
            # Solver iteration limits are not losses: don't print them from every kernel.
            quiet = int(mjw.OverflowType.ITERATIONS) | int(mjw.OverflowType.LS_ITERATIONS)
            self.wp_model.opt.warn_overflow = int(self.wp_model.opt.warn_overflow) & ~quiet
            self.wp_data = mjw.put_data(
                mjm,
                self.mj_data,
                nworld=num_worlds,
                nconmax=self.contacts_per_world,
                njmax=self.constraints_per_world,
            )
        wp.synchronize_device(self.wp_device)
        self._bind_views()
        self._graphs: dict[str, wp.Graph] = {}
        self.graph_epoch = 0
        """Counts the changes to the work of a physics step (hooks, contact forces); a CUDA
        graph captured at another epoch lacks them."""
        self._external_capture = False
        self._capture_stream: wp.Stream | None = None
        self._steps_since_check = 0
        self._contact_ids: wp.array | None = None
        self._contact_force: wp.array | None = None
        self._contact_force_w: torch.Tensor | None = None
        self._after_physics: list[Callable[[], object]] = []
        self._kinematics_hooks: list[Callable[[], None]] = []
        self.model_writes = ModelFieldGuard(cfg.per_world_fields)
        """Which model fields the running event term declared (``sim/model_fields.py``)."""
        self.divergence_guard: DivergenceGuard | None = None
        if cfg.divergence.enabled:
            # the initial (keyframe) configuration is where a diverged world waits for reset
            self.divergence_guard = DivergenceGuard(
                cfg.divergence, self.mj_data.qpos, self.wp_data, num_worlds, self.wp_device)
        self.host_physics = (MujocoPhysics(self, cfg.threads or default_threads())
                             if self.physics == "mujoco" else None)
        self.diverged = (
            self.divergence_guard.diverged if self.divergence_guard is not None
            else torch.zeros(num_worlds, dtype=torch.bool, device=self.device))
        """(N,) bool: the world diverged in the last physics step and was put at rest in the
        initial configuration (always False with the guard off)."""

    # ------------------------------------------------------------------ views
    def _bind_views(self) -> None:
        d = self.wp_data
        self.qpos = wp.to_torch(d.qpos)
        self.qvel = wp.to_torch(d.qvel)
        self.qacc = wp.to_torch(d.qacc)
        self.qacc_warmstart = wp.to_torch(d.qacc_warmstart)
        self.act = wp.to_torch(d.act)
        self.time = wp.to_torch(d.time)
        self.ctrl = wp.to_torch(d.ctrl)
        self.xpos = wp.to_torch(d.xpos)
        self.xquat = wp.to_torch(d.xquat)
        self.cvel = wp.to_torch(d.cvel)
        self.subtree_com = wp.to_torch(d.subtree_com)
        self.xfrc_applied = wp.to_torch(d.xfrc_applied)
        self.actuator_force = wp.to_torch(d.actuator_force)
        self.qfrc_actuator = wp.to_torch(d.qfrc_actuator)
        self.site_xpos = wp.to_torch(d.site_xpos)
        self.mocap_pos = wp.to_torch(d.mocap_pos)
        self.mocap_quat = wp.to_torch(d.mocap_quat)
        self.sensordata = wp.to_torch(d.sensordata)
        self.geom_xpos = wp.to_torch(d.geom_xpos)
        self.overflow = wp.to_torch(d.overflow)
        # mujoco-warp's contact buffer, shared by all worlds: entries >= nacon[0] are stale.
        self.naconmax = int(d.naconmax)
        self.nacon = wp.to_torch(d.nacon)  # (1,) contacts detected, all worlds together
        self.contact_geom = wp.to_torch(d.contact.geom)  # (naconmax, 2) geom ids
        self.contact_worldid = wp.to_torch(d.contact.worldid)  # (naconmax,)
        self.contact_dist = wp.to_torch(d.contact.dist)  # (naconmax,) < 0: penetration
        self.contact_frame = wp.to_torch(d.contact.frame)  # (naconmax, 3, 3) row 0: normal
        self.body_rootid = torch.as_tensor(
            self.mj_model.body_rootid, device=self.device, dtype=torch.long
        )

    # ------------------------------------------------------------------ contact forces
    def enable_contact_forces(self) -> None:
        """From the next step on, compute every contact's force after the last substep.

        Graphs captured before are dropped (they lack the computation). Until the first
        step the forces read zero."""
        if self._contact_force is not None:
            return
        with wp.ScopedDevice(self.wp_device):
            self._contact_ids = wp.array(np.arange(self.naconmax, dtype=np.int32), dtype=int)
            self._contact_force = wp.zeros(self.naconmax, dtype=wp.spatial_vector)
        self._contact_force_w = wp.to_torch(self._contact_force)
        self.drop_graphs()

    @property
    def has_contact_forces(self) -> bool:
        return self._contact_force_w is not None

    @property
    def contact_force_w(self) -> torch.Tensor:
        """(naconmax, 6) world-frame force xyz and torque xyz of each contact of the last
        step, the force acting on ``contact_geom[:, 1]`` from ``contact_geom[:, 0]``; entries
        at and beyond ``nacon`` are stale (zero before the first step). Needs
        ``enable_contact_forces``."""
        if self._contact_force_w is None:
            raise ContactMimicError(
                "contact forces are off; call Simulator.enable_contact_forces() before stepping"
            )
        return self._contact_force_w

    def run_after_physics(self, fn: Callable[[], object]) -> None:
        """Run ``fn`` (device work only, e.g. a contact reduction) after every
        ``physics_step``, on torch's current stream (so it is part of a captured env step)."""
        self._after_physics.append(fn)

    def add_kinematics_hook(self, fn: Callable[[], None]) -> None:
        """Launch ``fn`` (warp kernels reading body poses, e.g. distances) after every
        kinematics pass: at the end of each physics step and after each reset write. Graphs
        captured before are dropped (they lack the launch)."""
        self._kinematics_hooks.append(fn)
        self.drop_graphs()

    def _contact_forces(self) -> None:
        if self._contact_force is None or self._contact_ids is None:
            return
        # the kernel writes every entry below nacon and skips the rest (stale, unread)
        # mujoco-warp 4.0 exports contact_force (mujoco_warp._src.support); pinned to 4.0.x
        mjw.contact_force(self.wp_model, self.wp_data, self._contact_ids, True, self._contact_force)

    def model_field(self, name: str) -> torch.Tensor:
        """Zero-copy torch view of a device model field (per world if listed in
        ``SimCfg.per_world_fields``, else one shared copy with leading size 1). While an
        event term runs (``model_writes.declared``) only the fields it declared."""
        self.model_writes.check(name)
        return wp.to_torch(getattr(self.wp_model, name))

    def body_lin_vel_w(self) -> torch.Tensor:
        """World linear velocity of every body origin, (N, nbody, 3)."""
        ang = self.cvel[..., :3]
        lin_at_com = self.cvel[..., 3:]
        offset = self.xpos - self.subtree_com[:, self.body_rootid]
        return lin_at_com + torch.cross(ang, offset, dim=-1)

    def body_ang_vel_w(self) -> torch.Tensor:
        """World angular velocity of every body, (N, nbody, 3)."""
        return self.cvel[..., :3]

    # ------------------------------------------------------------------ stepping
    def _substeps(self) -> None:
        host = self.host_physics
        if host is not None:
            host.step(self.cfg.decimation)  # its kinematics pass, contacts and forces included
        else:
            for _ in range(self.cfg.decimation):
                mjw.step(self.wp_model, self.wp_data)
        guard = self.divergence_guard
        if guard is not None:  # before anything reads the state of a world that blew up
            guard.check()
        if host is None:
            self._contact_forces()  # once per control step, from the last substep's contacts
        if guard is not None and self._contact_force is not None:
            guard.zero_contact_forces(self._contact_force)
        # mj_step leaves body poses and velocities as they were before its integration; one
        # kinematics pass makes them those of the new qpos/qvel, which everything after the
        # physics (terminations, rewards, observations) reads. (The host ran it already; it
        # repeats it only for the worlds the guard restored.)
        self._kinematics()

    def _kinematics(self) -> None:
        if self.host_physics is not None:
            self.host_physics.kinematics()  # the worlds whose state was written, if any
        else:
            mjw.kinematics(self.wp_model, self.wp_data)
            mjw.com_pos(self.wp_model, self.wp_data)
            mjw.com_vel(self.wp_model, self.wp_data)
        for fn in self._kinematics_hooks:
            fn()

    def step(self) -> None:
        """Advance every world by one control step (``decimation`` physics steps)."""
        self.physics_step()
        self.after_step()

    def physics_step(self) -> None:
        """The device work of ``step`` (no host interaction; capturable)."""
        self._launch("step", self._substeps)
        for fn in self._after_physics:
            fn()

    def after_step(self) -> None:
        """Host-side cadence: every ``overflow_check_interval`` steps, check overflows."""
        if self.cfg.overflow_check_interval > 0:
            self._steps_since_check += 1
            if self._steps_since_check >= self.cfg.overflow_check_interval:
                self.check_overflow()

    @contextlib.contextmanager
    def external_capture(self) -> Iterator[None]:
        """While torch captures a CUDA graph: launch warp work eagerly on torch's capture
        stream (recorded into torch's graph) and tell warp a capture is under way."""
        stream = wp.stream_from_torch(torch.cuda.current_stream(self.device))
        # Warp finds an active capture by its Stream object (``device.captures``): the
        # launches must reuse this very object, or conditional nodes (the solver's
        # ``capture_while``) fall back to a host loop that synchronises mid-capture.
        self._capture_stream = stream
        self._external_capture = True
        try:
            with (
                wp.ScopedDevice(self.wp_device),
                wp.ScopedCapture(device=self.wp_device, stream=stream, external=True),
            ):
                yield
        finally:
            self._external_capture = False
            self._capture_stream = None

    def forward_kinematics(self) -> None:
        """Recompute body poses and velocities from qpos/qvel (after a reset write); the
        contacts and forces of the reset worlds are recomputed by the next step. Worlds whose
        state was not written get the same values again (the step ended with this pass)."""
        self._launch("kinematics", self._kinematics)

    def pose_kinematics(self) -> None:
        """Body and geom poses of the current qpos (mujoco-warp's kinematics alone: no com
        quantities, no kinematics hooks), e.g. to detect contacts of a state just written;
        ``forward_kinematics`` does the whole pass."""
        self._launch("pose_kinematics", lambda: mjw.kinematics(self.wp_model, self.wp_data))

    def detect_contacts(self) -> None:
        """Collision detection alone (mujoco-warp's broadphase and narrowphase) on the
        current geom poses, every world: the contact buffer (``contact_geom``,
        ``contact_dist``, ``contact_frame``, ``contact_worldid``, ``nacon``) then holds the
        contacts of this state, no forces. Between physics steps only: the next step
        detects its own contacts, and the contact forces of the last step
        (``contact_force_w``, the reductions) are left as they were."""
        self._launch("detect_contacts", lambda: mjw.collision(self.wp_model, self.wp_data))

    def launch(self, name: str, fn: Callable[[], None]) -> None:
        """Run warp work ``fn`` on torch's current stream (as a cached warp graph on CUDA;
        recorded into torch's graph while the env step is being captured)."""
        self._launch(name, fn)

    def _launch(self, name: str, fn: Callable[[], None]) -> None:
        with wp.ScopedDevice(self.wp_device):
            if not self.wp_device.is_cuda:
                fn()
                return
            stream = self._capture_stream or wp.stream_from_torch(
                torch.cuda.current_stream(self.device)
            )
            if not self.cfg.use_cuda_graph or self._external_capture:
                # No event sync with warp's previous stream: during an external (torch)
                # capture that stream is not capturing, and a dependency on it would
                # invalidate the capture. Torch's stream already orders the work.
                with wp.ScopedStream(stream, sync_enter=False, sync_exit=False):
                    fn()
                return
            graph = self._graphs.get(name)
            if graph is None:
                graph = self._graphs[name] = self._capture(fn)
            wp.capture_launch(graph, stream=stream)

    def _capture(self, fn: Callable[[], None]) -> wp.Graph:
        torch.cuda.synchronize(self.device)
        # Warm-up outside the capture compiles and loads every kernel (for the step graph
        # this advances the worlds by one extra control step, once).
        fn()
        wp.synchronize_device(self.wp_device)
        with wp.ScopedCapture(device=self.wp_device) as capture:
            fn()
        wp.synchronize_device(self.wp_device)
        return capture.graph

    def drop_graphs(self) -> None:
        """Forget the captured warp graphs (they are captured again on the next launch) and
        count the change in ``graph_epoch``, so that a graph captured around them (the env
        step's) is captured again too."""
        self._graphs.clear()
        self.graph_epoch += 1

    def clear_warmstart(self, env_mask: torch.Tensor) -> None:
        """Forget the solver warm start of reset worlds (their old contacts are gone)."""
        self.qacc_warmstart.masked_fill_(env_mask[:, None], 0.0)

    # ------------------------------------------------------------------ checks
    def check_overflow(self) -> None:
        """Raise if any world dropped contacts or constraints since the last check."""
        self._steps_since_check = 0
        flags = _or_reduce(self.overflow)
        lost = [entry for bit, entry in _LOSSY_OVERFLOWS.items() if flags & bit]
        if lost:
            what = ", ".join(w for w, _ in lost)
            settings = " and ".join(dict.fromkeys(setting for _, setting in lost))
            raise SimulationBufferOverflowError(
                f"mujoco-warp buffer overflow: {what} exceeded with "
                f"{self.contacts_per_world} contacts and {self.constraints_per_world} "
                f"constraint rows per world; raise {settings} and rerun"
            )
        self.overflow.zero_()


def _or_reduce(x: torch.Tensor) -> int:
    """Bitwise OR of all entries (one host sync)."""
    values = torch.unique(x)
    out = 0
    for v in values.tolist():
        out |= int(v)
    return out
