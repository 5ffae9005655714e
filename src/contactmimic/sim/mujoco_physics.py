"""The physics substeps of a one-world CPU simulation on MuJoCo's C library.

mujoco-warp on warp's CPU device launches a hundred kernels per substep from Python, which
caps one world at a few control steps per second: too slow to watch a policy live. MuJoCo's
own ``mj_step`` runs the same model (same integrator, solver and contact parameters) a
hundred times faster for one world. This class runs the ``decimation`` substeps there and
writes the results back into the mujoco-warp data, so everything after the physics (the
kinematics pass, distances, contact reductions, managers) reads the same buffers as with
mujoco-warp physics.

What crosses over, each control step:
- into ``MjData``: the state the env may have written (``qpos``, ``qvel``, ``act``,
  ``ctrl``, ``qacc_warmstart``, ``xfrc_applied``, mocap poses) and world 0's copy of the
  per-world model fields (events randomise those);
- back: ``qpos``, ``qvel``, ``act``, ``qacc``, ``qacc_warmstart``, ``time``, actuator
  forces, sensors, the kinematics pass of the new state (body, geom and site poses, com
  quantities: ``KINEMATICS``), and the contact buffer (geoms, world 0, count) with each contact's
  world-frame force, mujoco-warp's ``contact_force`` convention (force on ``geom[1]`` from
  ``geom[0]``).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import torch
import warp as wp

from contactmimic.errors import ContactMimicError, SimulationBufferOverflowError

if TYPE_CHECKING:
    from contactmimic.sim.simulator import Simulator

STATE_IN = ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "xfrc_applied", "mocap_pos",
            "mocap_quat")
"""What the env may have written into the mujoco-warp data since the last step."""

STATE_OUT = ("qpos", "qvel", "act", "qacc", "qacc_warmstart", "actuator_force",
             "qfrc_actuator", "sensordata")
"""What the substeps produce, besides the kinematics and the contacts."""

KINEMATICS = ("xpos", "xquat", "xmat", "xipos", "ximat", "xanchor", "xaxis", "geom_xpos",
              "geom_xmat", "site_xpos", "site_xmat", "subtree_com", "cinert", "cdof", "cvel",
              "cdof_dot")
"""What mujoco-warp's kinematics pass (``kinematics``, ``com_pos``, ``com_vel``) writes."""

PHYSICS_ENGINES = ("mujoco-warp", "mujoco")
"""``SimCfg.physics``: mujoco-warp kernels (any device, N worlds) or MuJoCo's C library
(CPU, one world; for watching a policy live)."""


class MujocoPhysics:
    """Steps world 0 of ``sim`` with ``mujoco.mj_step``."""

    def __init__(self, sim: Simulator) -> None:
        if sim.num_worlds != 1 or sim.device.type != "cpu":
            raise ContactMimicError(
                "physics 'mujoco' steps one world on the CPU; build the env with num_envs=1 "
                "and device 'cpu', or use physics 'mujoco-warp'")
        self.sim = sim
        self.model = copy.copy(sim.mj_model)  # world 0's randomised fields go here
        self.data = mujoco.MjData(self.model)
        self._force = np.zeros(6)
        self._np = {name: getattr(sim, name)[0].numpy() for name in {*STATE_IN, *STATE_OUT}}
        self._time = sim.time.numpy()
        self._fields = [(name, sim.model_field(name)) for name in sim.per_world_fields]
        self._kinematics_out = [
            (name, wp.to_torch(getattr(sim.wp_data, name))[0].numpy()) for name in KINEMATICS]

    def _sync_model(self) -> None:
        for name, field in self._fields:
            target = getattr(self.model, name)
            np.copyto(target, field[0].numpy().reshape(target.shape))

    def step(self, substeps: int) -> None:
        m, d, v = self.model, self.data, self._np
        self._sync_model()
        for name in STATE_IN:
            np.copyto(getattr(d, name), v[name])
        for _ in range(substeps):
            mujoco.mj_step(m, d)
        for name in STATE_OUT:
            np.copyto(v[name], getattr(d, name))
        # The kinematics pass of the new state, here rather than as mujoco-warp launches
        # (the same quantities, a fraction of the time for one world).
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        for name, out in self._kinematics_out:
            np.copyto(out, getattr(d, name).reshape(out.shape))
        self._time[...] = d.time
        self._write_contacts()

    def _write_contacts(self) -> None:
        """The last substep's contacts, as mujoco-warp's contact buffer holds them."""
        sim, d = self.sim, self.data
        n = int(d.ncon)
        if n > sim.naconmax:
            raise SimulationBufferOverflowError(
                f"{n} contacts but the buffer holds {sim.naconmax}; raise "
                "SimCfg.contacts_per_world (cm-train --contacts-per-world N) and rerun")
        sim.nacon[0] = n
        if n == 0:
            if sim.has_contact_forces:
                sim.contact_force_w.zero_()
            return
        contact = d.contact
        sim.contact_geom[:n] = torch.from_numpy(contact.geom[:n].astype(np.int32))
        sim.contact_worldid[:n] = 0
        if not sim.has_contact_forces:
            return
        forces = np.zeros((n, 6))
        for i in range(n):
            mujoco.mj_contactForce(self.model, d, i, self._force)
            frame = contact.frame[i].reshape(3, 3)  # rows: normal, tangent, tangent
            forces[i, :3] = frame.T @ self._force[:3]
            forces[i, 3:] = frame.T @ self._force[3:]
        out = sim.contact_force_w
        out.zero_()
        out[:n] = torch.from_numpy(forces).to(out.dtype)
