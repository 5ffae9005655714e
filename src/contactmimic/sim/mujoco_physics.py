"""The physics substeps of a CPU simulation on MuJoCo's C library, for any number of worlds.

mujoco-warp on warp's CPU device launches about a hundred kernels per substep from Python;
MuJoCo's own ``mj_step`` runs the same model (same integrator, solver and contact
parameters) one world at a time, much faster on a CPU. Each world has its own ``MjData``
and, when events randomise model fields, its own ``MjModel`` carrying that world's values.
A persistent pool of threads steps contiguous chunks of worlds (MuJoCo releases the GIL
inside its calls). The results are written back into the mujoco-warp data, so everything
after the physics (distances, contact reductions, managers) reads the same buffers as with
mujoco-warp physics.

``mujoco.rollout`` steps many models in threads too, but its ``MjData`` are per thread: the
contacts, constraint forces and warm start of each world would be lost after the call, and
those are what the contact reduction and the next step need.

What crosses over, each control step:
- into each world's ``MjData``: the state the env may have written (``time``, ``qpos``,
  ``qvel``, ``act``, ``qacc_warmstart``, ``ctrl``, ``xfrc_applied``, mocap poses: one
  ``mj_setState``), and the per-world model fields that changed since the last step;
- back: ``qpos``, ``qvel``, ``act``, ``qacc``, ``qacc_warmstart``, ``time``, actuator
  forces, sensors, the kinematics pass of the new state (body, geom and site poses, com
  quantities: ``KINEMATICS``), and the contact buffer (geoms, world id, count) with each
  contact's world-frame force (``sim/host_contacts.py``). Each output is one
  ``np.concatenate`` over the worlds' ``MjData`` views into the float32 buffer.

A world MuJoCo finds unstable (its bad-qpos/qvel/qacc warning: ``mj_step`` then resets
that ``MjData``) comes back with a NaN state, so the divergence guard flags and restores it
as it does a mujoco-warp world that blew up (and MuJoCo prints nothing).
"""

from __future__ import annotations

import copy
import os
import weakref
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import torch
import warp as wp

from contactmimic.sim.host_buffers import HostBuffers
from contactmimic.sim.host_contacts import ContactLists, check_capacity, write_contacts

_S = mujoco.mjtState
STATE_IN = (("time", _S.mjSTATE_TIME), ("qpos", _S.mjSTATE_QPOS), ("qvel", _S.mjSTATE_QVEL),
            ("act", _S.mjSTATE_ACT), ("qacc_warmstart", _S.mjSTATE_WARMSTART),
            ("ctrl", _S.mjSTATE_CTRL), ("xfrc_applied", _S.mjSTATE_XFRC_APPLIED),
            ("mocap_pos", _S.mjSTATE_MOCAP_POS), ("mocap_quat", _S.mjSTATE_MOCAP_QUAT))
"""What the env may have written into the mujoco-warp data since the last step, in
``mj_setState``'s order (that of the ``mjtState`` bits)."""

POSE_IN = ("qpos", "qvel", "mocap_pos", "mocap_quat")
"""What a kinematics pass reads (a reset writes these)."""

STATE_OUT = ("qpos", "qvel", "act", "qacc", "qacc_warmstart", "actuator_force",
             "qfrc_actuator", "sensordata")
"""What the substeps produce, besides the time, the kinematics and the contacts."""

KINEMATICS = ("xpos", "xquat", "xmat", "xipos", "ximat", "xanchor", "xaxis", "geom_xpos",
              "geom_xmat", "site_xpos", "site_xmat", "subtree_com", "cinert", "cdof", "cvel",
              "cdof_dot")
"""What mujoco-warp's kinematics pass (``kinematics``, ``com_pos``, ``com_vel``) writes."""

_UNSTABLE = slice(int(mujoco.mjtWarning.mjWARN_BADQPOS),
                  int(mujoco.mjtWarning.mjWARN_BADQACC) + 1)
"""MuJoCo's bad qpos / qvel / qacc warnings (consecutive in ``mjtWarning``)."""
_ARMED = 2
"""What those warning counts are set to before a step: ``mj_step`` resets an unstable
``MjData`` (its warnings included) and then counts the warning once, so a count below this
after the step means the world was reset. (A count that is not zero also keeps MuJoCo from
printing the warning: the divergence guard reports diverged worlds.)"""


def default_threads() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)


def _state_spec(names: tuple[str, ...]) -> int:
    spec = 0
    for name, bit in STATE_IN:
        if name in names:
            spec |= int(bit)
    return spec


class MujocoPhysics:
    """Steps every world of ``sim`` with ``mujoco.mj_step`` in ``threads`` threads. ``sim``
    is the ``Simulator`` that holds this engine, seen as the buffers the step reads and
    writes (``HostBuffers``)."""

    def __init__(self, sim: HostBuffers, threads: int) -> None:
        self.sim = sim
        n = sim.num_worlds
        self.num_worlds = n
        self._fields = [(name, sim.model_field(name)) for name in sim.per_world_fields]
        # One model for all worlds unless events randomise model fields: then each world
        # carries its own values (mj_step only reads the model, so threads may share one).
        shared = sim.mj_model
        self.models = [copy.copy(shared) for _ in range(n)] if self._fields else [shared] * n
        self.datas = [mujoco.MjData(m) for m in self.models]
        self._synced = [f.clone().fill_(float("nan")) for _, f in self._fields]
        self.threads = max(1, min(threads, n))
        chunk = -(-n // self.threads)
        self._chunks = [(lo, min(lo + chunk, n)) for lo in range(0, n, chunk)]
        self._pool = (ThreadPoolExecutor(self.threads - 1, thread_name_prefix="mj-world")
                      if len(self._chunks) > 1 else None)
        if self._pool is not None:  # its threads end with this object (nothing else holds it)
            weakref.finalize(self, self._pool.shutdown, wait=False)
        self._pyramidal = int(shared.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
        self._spec_in = _state_spec(tuple(name for name, _ in STATE_IN))
        self._spec_pose = _state_spec(POSE_IN)
        self._state_in = np.zeros((n, mujoco.mj_stateSize(shared, self._spec_in)))
        self._pose_in = np.zeros((n, mujoco.mj_stateSize(shared, self._spec_pose)))
        self._substeps = 1
        self._time_out = np.zeros(n)
        self._warnings = [d.warning.number for d in self.datas]  # views into each MjData
        self._unstable = np.zeros(n, dtype=bool)
        self._kin_worlds: list[int] = []
        data = sim.wp_data
        out_names = (*STATE_OUT, *KINEMATICS)
        self._out = [(name, wp.to_torch(getattr(data, name)).numpy().reshape(n, -1),
                      [getattr(d, name).reshape(1, -1) for d in self.datas])
                     for name in out_names if getattr(self.datas[0], name).size > 0]
        self._kin_out = [entry for entry in self._out if entry[0] in KINEMATICS]
        self._written = {name: getattr(sim, name).clone() for name in POSE_IN}
        """The pose inputs as the host last computed kinematics for: a world whose values
        differ was written since (a reset) and needs a kinematics pass."""

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    # ------------------------------------------------------------------ model fields
    def _sync_model(self) -> torch.Tensor:
        """Copy the per-world model fields of the worlds whose values changed (events write
        them at startup and resets) into those worlds' models; returns those worlds."""
        any_changed = torch.zeros(self.num_worlds, dtype=torch.bool)
        for (name, field), synced in zip(self._fields, self._synced, strict=True):
            changed = (field != synced).reshape(self.num_worlds, -1).any(1)
            if not bool(changed.any()):
                continue
            values = field.numpy()
            for w in torch.nonzero(changed).flatten().tolist():
                target = getattr(self.models[w], name)
                np.copyto(target, values[w].reshape(target.shape))
            synced.copy_(field)
            any_changed |= changed
        return any_changed

    # ------------------------------------------------------------------ stepping
    def _pack_state(self, names: tuple[str, ...], out: np.ndarray) -> None:
        """The (N, nstate) float64 state of ``names`` (in ``mj_setState``'s order)."""
        n, sim = self.num_worlds, self.sim
        parts = [getattr(sim, name).numpy().reshape(n, -1) for name, _ in STATE_IN
                 if name in names]
        np.concatenate(parts, axis=1, out=out)

    def _run(self, fn: Callable[[int, int], ContactLists],
             ranges: list[tuple[int, int]]) -> list[ContactLists]:
        """``fn(lo, hi)`` of every range, the first on this thread, the others in the pool."""
        if self._pool is None or len(ranges) == 1:
            return [fn(lo, hi) for lo, hi in ranges]
        futures = [self._pool.submit(fn, lo, hi) for lo, hi in ranges[1:]]
        first = fn(*ranges[0])
        return [first, *(f.result() for f in futures)]

    def _step_chunk(self, lo: int, hi: int) -> ContactLists:
        models, datas, state, spec = self.models, self.datas, self._state_in, self._spec_in
        substeps, forces = self._substeps, self.sim.has_contact_forces
        contacts = ContactLists()
        for w in range(lo, hi):
            m, d = models[w], datas[w]
            mujoco.mj_setState(m, d, state[w], spec)
            warnings = self._warnings[w]
            warnings[_UNSTABLE] = _ARMED
            for _ in range(substeps):
                mujoco.mj_step(m, d)
            if warnings[_UNSTABLE].min() < _ARMED:  # mj_step found it unstable and reset it
                self._unstable[w] = True
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
            self._time_out[w] = d.time
            contacts.add(w, d, forces)
        return contacts

    def step(self, substeps: int) -> None:
        """``substeps`` physics steps of every world, then the kinematics pass of the new
        state and the last substep's contacts, all written back into the simulator."""
        sim = self.sim
        self._sync_model()
        self._pack_state(tuple(name for name, _ in STATE_IN), self._state_in)
        self._substeps = substeps
        self._unstable[:] = False
        per_chunk = self._run(self._step_chunk, self._chunks)
        for _, target, views in self._out:
            np.concatenate(views, axis=0, out=target)
        sim.time.copy_(torch.from_numpy(self._time_out))
        if self._unstable.any():  # the divergence guard takes them from here
            sim.qpos[torch.from_numpy(self._unstable)] = float("nan")
        contacts = ContactLists()
        for part in per_chunk:
            contacts.extend(part)
        write_contacts(sim, contacts, self._pyramidal)
        self._remember_pose()

    # ------------------------------------------------------------------ detection
    def detect_contacts(self, worlds: torch.Tensor) -> None:
        """The contacts of the worlds in ``worlds`` (bool, N) at their pose in the
        simulator's buffers (``qpos``, mocap poses), detected by MuJoCo's own collision on
        each world's ``MjData``, written into the simulator's contact buffer (geoms, world,
        distance, frame; those worlds only, no forces): the start clearance's detection,
        between physics steps. The next step sets every world's state again."""
        sim = self.sim
        index = torch.nonzero(worlds).flatten().tolist()
        self._pack_state(POSE_IN, self._pose_in)
        geom, world, dist, frame = [], [], [], []
        for w in index:
            m, d = self.models[w], self.datas[w]
            mujoco.mj_setState(m, d, self._pose_in[w], self._spec_pose)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            n = int(d.ncon)
            if n:
                c = d.contact
                geom.append(c.geom.copy())
                world.append(np.full(n, w, dtype=np.int32))
                dist.append(c.dist.copy())
                frame.append(c.frame.copy())
        total = sum(len(g) for g in geom)
        check_capacity(sim, total)
        sim.nacon[0] = total
        if total:
            sim.contact_geom[:total] = torch.from_numpy(np.concatenate(geom).astype(np.int32))
            sim.contact_worldid[:total] = torch.from_numpy(np.concatenate(world))
            sim.contact_dist[:total] = torch.from_numpy(np.concatenate(dist).astype(np.float32))
            sim.contact_frame[:total] = torch.from_numpy(
                np.concatenate(frame).reshape(total, 3, 3).astype(np.float32))

    # ------------------------------------------------------------------ kinematics
    def _remember_pose(self) -> None:
        for name, last in self._written.items():
            last.copy_(getattr(self.sim, name))

    def _written_worlds(self) -> torch.Tensor:
        n = self.num_worlds
        changed = torch.zeros(n, dtype=torch.bool)
        for name, last in self._written.items():
            now = getattr(self.sim, name)
            changed |= (now != last).reshape(n, -1).any(1)
        return changed

    def _kinematics_chunk(self, lo: int, hi: int) -> ContactLists:
        state, spec = self._pose_in, self._spec_pose
        for w in self._kin_worlds[lo:hi]:
            m, d = self.models[w], self.datas[w]
            mujoco.mj_setState(m, d, state[w], spec)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
        return ContactLists()

    def kinematics(self) -> None:
        """The kinematics pass of the worlds whose pose inputs or model fields were written
        since the host last computed them (resets, events, the divergence guard); the others
        keep theirs."""
        changed = self._written_worlds() | self._sync_model()  # a body offset moves it too
        if not bool(changed.any()):
            return
        self._pack_state(POSE_IN, self._pose_in)
        worlds = self._kin_worlds = torch.nonzero(changed).flatten().tolist()
        size = -(-len(worlds) // self.threads)
        self._run(self._kinematics_chunk,
                  [(lo, min(lo + size, len(worlds))) for lo in range(0, len(worlds), size)])
        index = np.asarray(worlds)
        for _, target, views in self._kin_out:
            target[index] = np.concatenate([views[w] for w in worlds], axis=0)
        self._remember_pose()
