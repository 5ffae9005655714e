"""The robot as a lab runs it, in MuJoCo's C library: the joint PD loop at its own rate
(1 kHz by default) computing torques from the policy's latest joint targets, the policy
at the contract's control rate, and the perturbations a lab tries before the real robot
(latency, PD gain scale, friction scale, pushes)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from contactmimic.deploy.contract import ContactSpec, PolicyContract
from contactmimic.deploy.observation import RobotAddresses, rotate_inverse
from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip


@dataclass(frozen=True)
class Perturbation:
    """What differs from the nominal robot (all off by default)."""

    latency_ms: float = 0.0
    """Delay between an observation and its joint targets reaching the PD loop."""
    kp_scale: float = 1.0
    """Factor on the PD stiffness of every joint (the damping stays)."""
    friction_scale: float = 1.0
    """Factor on the sliding friction of every geom (floor, robot, object)."""
    pushes: int = 0
    """Random pushes per episode, at uniform times after the first second."""
    push_speed: float = 0.5
    """Horizontal root velocity change of one push (m/s), in a random direction."""

    def label(self) -> str:
        parts = []
        if self.latency_ms:
            parts.append(f"latency {self.latency_ms:g} ms")
        if self.kp_scale != 1.0:
            parts.append(f"kp x{self.kp_scale:g}")
        if self.friction_scale != 1.0:
            parts.append(f"friction x{self.friction_scale:g}")
        if self.pushes:
            parts.append(f"{self.pushes} pushes of {self.push_speed:g} m/s")
        return ", ".join(parts) or "nominal"


class ContactForces:
    """|F|(b, p): the net contact force between the geoms of contact body b and those of
    object part p (MuJoCo's contact-sensor netforce: a contact counts +1 when its first geom
    is the body's, -1 when reversed), from ``mj_contactForce`` of every active contact."""

    def __init__(self, model: mujoco.MjModel, spec: ContactSpec) -> None:
        def gid(name: str) -> int:
            g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if g < 0:
                raise ContactMimicError(f"geom '{name}' of the policy's contacts is not in "
                                        "the scene; use the scene.xml shipped with it")
            return int(g)

        n = model.ngeom
        self.body_of = np.full(n, -1)
        self.part_of = np.full(n, -1)
        for i, b in enumerate(spec.bodies):
            self.body_of[[gid(g) for g in spec.body_geoms[b]]] = i
        for j, p in enumerate(spec.parts):
            self.part_of[[gid(g) for g in spec.part_geoms[p]]] = j
        self.shape = (len(spec.bodies), len(spec.parts))
        self._f6 = np.zeros(6)

    def magnitude(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        net = np.zeros((*self.shape, 3))
        for i in range(data.ncon):
            c = data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if self.body_of[g1] >= 0 and self.part_of[g2] >= 0:
                b, p, sign = self.body_of[g1], self.part_of[g2], 1.0
            elif self.body_of[g2] >= 0 and self.part_of[g1] >= 0:
                b, p, sign = self.body_of[g2], self.part_of[g1], -1.0
            else:
                continue
            mujoco.mj_contactForce(model, data, i, self._f6)
            frame = np.asarray(c.frame).reshape(3, 3)  # rows: normal, tangent 1, tangent 2
            net[b, p] += sign * (frame.T @ self._f6[:3])
        return np.linalg.norm(net, axis=-1)


class DeployPlant:
    """C MuJoCo stepping the scene with torque-controlled joints: every physics step (the
    PD rate) tau = clip(kp (q* - q) - kd qdot, -effort, effort) from the active targets q*."""

    def __init__(self, scene_xml: Path, contract: PolicyContract, pd_rate_hz: float = 1000.0,
                 perturbation: Perturbation | None = None, seed: int = 0) -> None:
        self.contract = contract
        self.perturbation = p = perturbation or Perturbation()
        try:
            self.model = mujoco.MjModel.from_xml_path(str(scene_xml))
        except ValueError as exc:
            raise ContactMimicError(f"scene {scene_xml} does not load in MuJoCo "
                                    f"({str(exc).splitlines()[0]}); re-export the policy") from exc
        m = self.model
        m.opt.timestep = 1.0 / pd_rate_hz
        ratio = contract.control_dt * pd_rate_hz
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-6:
            raise ContactMimicError(
                f"PD rate {pd_rate_hz:g} Hz is not a whole multiple of the policy's "
                f"{1.0 / contract.control_dt:g} Hz; pick e.g. 1000 or 200")
        self.substeps = round(ratio)
        self.addr = RobotAddresses.of(m, contract)
        for a in self.addr.actuators:  # the servo is ours: the actuator passes torque through
            m.actuator_gainprm[a] = 0.0
            m.actuator_gainprm[a, 0] = 1.0
            m.actuator_biasprm[a] = 0.0
            m.actuator_ctrllimited[a] = 0
            m.actuator_forcelimited[a] = 0
        m.geom_friction[:, 0] *= p.friction_scale
        self.data = mujoco.MjData(m)
        self.kp = contract.kp * p.kp_scale
        self.kd = contract.kd
        self.delay_steps = round(p.latency_ms * 1e-3 * pd_rate_hz)
        self.rng = np.random.default_rng(seed)
        self.contacts = ContactForces(m, contract.contact) if contract.contact else None
        self.object_body = -1
        if contract.contact is not None:
            self.object_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY,
                                                 contract.contact.object_body)
        self.step_count = 0
        self._pending: deque[tuple[int, np.ndarray]] = deque()
        self.target = contract.default_joint_pos.copy()
        self.torque = np.zeros(contract.num_joints)
        self.push_steps: set[int] = set()

    # episode start ---------------------------------------------------------------
    def place_on_reference(self, clip: MotionClip, frame: int = 0, episode_steps: int = 0) -> None:
        """The robot exactly on the clip's frame (pose and velocity), the object where the
        clip has it, and the episode's pushes drawn."""
        m, d, a = self.model, self.data, self.addr
        mujoco.mj_resetData(m, d)
        r, v = a.root_qpos, a.root_dof
        d.qpos[r : r + 3] = clip.root_pos[frame]
        d.qpos[r + 3 : r + 7] = clip.root_quat[frame]
        d.qvel[v : v + 3] = clip.root_lin_vel[frame]
        d.qvel[v + 3 : v + 6] = rotate_inverse(clip.root_quat[frame].astype(np.float64),
                                               clip.root_ang_vel[frame].astype(np.float64))
        d.qpos[a.joint_qpos] = clip.joint_pos[frame]
        d.qvel[a.joint_dof] = clip.joint_vel[frame]
        if self.object_body >= 0 and clip.object_pose is not None:
            self.write_object_pose(clip.object_pose[frame])
        mujoco.mj_forward(m, d)
        self.step_count = 0
        self._pending.clear()
        self.target = np.asarray(clip.joint_pos[frame], dtype=np.float64).copy()
        p = self.perturbation
        first = round(1.0 / m.opt.timestep)
        last = episode_steps * self.substeps
        self.push_steps = set()
        if p.pushes and last > first:
            self.push_steps = {int(s) for s in self.rng.integers(first, last, size=p.pushes)}

    def write_object_pose(self, pose: np.ndarray) -> None:
        m, d, b = self.model, self.data, self.object_body
        mocap = int(m.body_mocapid[b])
        if mocap >= 0:
            d.mocap_pos[mocap], d.mocap_quat[mocap] = pose[:3], pose[3:7]
            return
        j = int(m.body_jntadr[b])
        if j >= 0 and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            q = int(m.jnt_qposadr[j])
            d.qpos[q : q + 7] = pose[:7]
            d.qvel[int(m.jnt_dofadr[j]) : int(m.jnt_dofadr[j]) + 6] = 0.0

    # one policy tick ----------------------------------------------------------------
    def targets_from_action(self, action: np.ndarray) -> np.ndarray:
        c = self.contract
        target = c.default_joint_pos + c.action_scale * np.asarray(action, dtype=np.float64)
        return np.clip(target, c.joint_target_limits[:, 0], c.joint_target_limits[:, 1])

    def control_step(self, target: np.ndarray) -> None:
        """Hand ``target`` to the PD loop (after the latency) and run one control period."""
        self._pending.append((self.step_count + self.delay_steps, np.asarray(target)))
        m, d, a = self.model, self.data, self.addr
        for _ in range(self.substeps):
            while self._pending and self._pending[0][0] <= self.step_count:
                self.target = self._pending.popleft()[1]
            if self.step_count in self.push_steps:
                angle = self.rng.uniform(0.0, 2.0 * np.pi)
                d.qvel[a.root_dof : a.root_dof + 2] += self.perturbation.push_speed * np.array(
                    [np.cos(angle), np.sin(angle)])
            q, qd = d.qpos[a.joint_qpos], d.qvel[a.joint_dof]
            tau = self.kp * (self.target - q) - self.kd * qd
            self.torque = np.clip(tau, -self.contract.effort, self.contract.effort)
            d.ctrl[a.actuators] = self.torque
            mujoco.mj_step(m, d)
            self.step_count += 1
        mujoco.mj_forward(m, d)  # poses and contacts of the state reached

    def contact_force(self) -> np.ndarray:
        """(B, P) |F|(b, p) in the state reached (N)."""
        if self.contacts is None:
            raise ContactMimicError("the policy has no contact bodies")
        return self.contacts.magnitude(self.model, self.data)

    def object_pos(self) -> np.ndarray | None:
        return None if self.object_body < 0 else np.array(self.data.xpos[self.object_body])
