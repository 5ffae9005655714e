"""``cm-deploy --dds``: the exported policy driving the G1 (or its twin) through Unitree's
low-level topics. Each 20 ms (the contract's control period) it takes every ``rt/lowstate``
that arrived (CRC-checked, counted by ``tick``), builds the actor observation from the
newest one exactly as the deploy check does (``ObservationBuilder`` on a MuJoCo state made of
the IMU's orientation and angular velocity and the encoders: only onboard terms read it),
runs ``policy.onnx`` under onnxruntime, and publishes ``rt/lowcmd`` with the joint targets
and the contract's kp / kd. Phases and clamps: ``safety.py``. No torch, no warp."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from contactmimic.deploy.contract import PolicyContract
from contactmimic.deploy.dds import DdsLink, DeployLinkError, LinkStats
from contactmimic.deploy.episode import LabelSchedule, OnnxPolicy, schedule_labels
from contactmimic.deploy.observation import ObservationBuilder, ObservationInputs
from contactmimic.deploy.safety import SafetyCfg, ramp
from contactmimic.deploy.unitree_hg import (
    NUM_MOTORS,
    LowCmd_,
    LowState_,
    MotorCmd_,
    lowcmd_crc,
    lowstate_crc,
)
from contactmimic.motion.clip import MotionClip


@dataclass
class ControllerLog:
    """Per policy tick: the state it answered (its ``tick``), the reference frame, the
    label, the deploy check's joint targets (before the safety clamps) and those sent."""

    tick: list[int] = field(default_factory=list)
    seq: list[int] = field(default_factory=list)
    """The sequence number of the command sent (``reserve[0]``)."""
    frame: list[int] = field(default_factory=list)
    label: list[np.ndarray] = field(default_factory=list)
    targets: list[np.ndarray] = field(default_factory=list)
    sent: list[np.ndarray] = field(default_factory=list)
    clamped: int = 0


@dataclass
class Operator:
    """What the operator asked for while running (keys): stop, or a label mode."""

    stop: bool = False
    label_mode: str | None = None


def targets_from_action(contract: PolicyContract, action: np.ndarray) -> np.ndarray:
    """``DeployPlant.targets_from_action``: the deploy check's joint targets."""
    target = contract.default_joint_pos + contract.action_scale * np.asarray(action, np.float64)
    return np.clip(target, contract.joint_target_limits[:, 0], contract.joint_target_limits[:, 1])


class DdsController:
    def __init__(self, policy: OnnxPolicy, contract: PolicyContract, clip: MotionClip,
                 scene: Path, link: DdsLink, safety: SafetyCfg, schedule: LabelSchedule,
                 state_period_ms: int = 2) -> None:
        from contactmimic.robots.g1 import constants

        self.policy, self.contract, self.clip = policy, contract, clip
        self.link, self.safety, self.schedule = link, safety, schedule
        self.model = mujoco.MjModel.from_xml_path(str(scene))
        self.data = mujoco.MjData(self.model)
        self.builder = ObservationBuilder(contract, self.model, clip)
        self.motor = np.array([list(constants.JOINT_NAMES).index(j) for j in contract.joint_names])
        self.mask = contract.contact.task_mask() if contract.contact is not None else None
        self.stats = LinkStats()
        self.state_period_ms = state_period_ms
        self.state: LowState_ | None = None
        self.state_time = -np.inf
        self.seq = 0
        self.log = ControllerLog()

    # the link -------------------------------------------------------------------------
    def poll(self) -> LowState_ | None:
        """Every state that arrived (counted; a bad CRC dropped); the newest valid one."""
        for s in self.link.take_all():
            if lowstate_crc(s) != s.crc:
                self.stats.crc_errors += 1
                continue
            self.stats.count(int(s.tick), self.state_period_ms)
            self.state, self.state_time = s, time.perf_counter()
        return self.state

    def measured(self, s: LowState_) -> tuple[np.ndarray, np.ndarray]:
        ms = s.motor_state
        return (np.array([ms[i].q for i in self.motor]), np.array([ms[i].dq for i in self.motor]))

    def send(self, q: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> LowCmd_:
        """One ``rt/lowcmd``: the policy's joints enabled with (q, kp, kd), the other slots
        off; ``mode_machine`` echoed from the state, ``reserve[0]`` our sequence number."""
        motors = [MotorCmd_() for _ in range(NUM_MOTORS)]
        for j, i in enumerate(self.motor):
            motors[i] = MotorCmd_(mode=1, q=float(q[j]), kp=float(kp[j]), kd=float(kd[j]))
        self.seq += 1
        cmd = LowCmd_(mode_machine=self.state.mode_machine if self.state else 0,
                      motor_cmd=motors, reserve=[self.seq, 0, 0, 0])
        cmd.crc = lowcmd_crc(cmd)
        self.link.write(cmd)
        return cmd

    def send_damping(self) -> None:
        n = self.contract.num_joints
        self.send(np.zeros(n), np.zeros(n), self.safety.damping_kd)

    # the observation --------------------------------------------------------------------
    def state_data(self, s: LowState_) -> mujoco.MjData:
        """A MuJoCo state of what the robot measures: the root at the origin turned by the
        IMU's orientation, spinning at its angular velocity, the joints at the encoders'.
        Position and linear velocity are unknown (zero): onboard terms do not read them."""
        d, a = self.data, self.builder.addr
        q, dq = self.measured(s)
        d.qpos[:] = self.model.qpos0
        d.qvel[:] = 0.0
        d.qpos[a.root_qpos + 3:a.root_qpos + 7] = s.imu_state.quaternion
        d.qvel[a.root_dof + 3:a.root_dof + 6] = s.imu_state.gyroscope
        d.qpos[a.joint_qpos] = q
        d.qvel[a.joint_dof] = dq
        mujoco.mj_kinematics(self.model, d)
        return d

    def label(self, k: int, operator: Operator) -> np.ndarray | None:
        if self.mask is None:
            return None
        mode = operator.label_mode or self.schedule.mode_at(k * self.contract.control_dt)
        return schedule_labels(self.clip, self.mask, mode, k).max(-1)

    # the run ----------------------------------------------------------------------------
    def wait_for_state(self, timeout_s: float, where: str) -> LowState_:
        end = time.perf_counter() + timeout_s
        while time.perf_counter() < end:
            s = self.poll()
            if s is not None:
                return s
            time.sleep(0.005)
        raise DeployLinkError(
            f"no low state on rt/lowstate ({where}) within {timeout_s:g} s; is the robot or "
            "cm-deploy-sim running on that domain and interface? Nothing was commanded")

    def damp_and_stop(self) -> None:
        end = time.perf_counter() + self.safety.stop_damping_s
        while True:
            self.poll()
            self.send_damping()
            if time.perf_counter() >= end:
                self.link.flush()
                return
            time.sleep(self.contract.control_dt)

    def run(self, duration_s: float | None, operator: Operator,
            on_tick: Callable[[str], None] | None = None) -> str:
        """Damping, ramp, policy until ``duration_s`` (from the first state) or the stop
        key; then damping. Returns why it stopped; a stale state raises after damping."""
        c, sf = self.contract, self.safety
        dt = c.control_dt
        start = time.perf_counter()
        q_ramp: np.ndarray | None = None
        k, tick = 0, 0
        last_action = np.zeros(c.num_joints)
        self.builder.start_episode()
        try:
            while True:
                tick += 1
                s = self.poll()
                now = time.perf_counter()
                if s is None or now - self.state_time > sf.state_timeout_s:
                    self.damp_and_stop()
                    raise DeployLinkError(
                        f"no low state for {1000 * sf.state_timeout_s:g} ms (the robot or "
                        "twin stopped publishing): damping was sent and the run stopped")
                t = now - start
                if operator.stop or (duration_s is not None and t >= duration_s):
                    self.damp_and_stop()
                    return "stop key" if operator.stop else "duration reached"
                q, dq = self.measured(s)
                if t < sf.damping_s:
                    phase = "damping"
                    self.send_damping()
                elif t < sf.damping_s + sf.ramp_s:
                    phase = "ramp"
                    q_ramp = q.copy() if q_ramp is None else q_ramp
                    goal = np.asarray(self.clip.joint_pos[0], np.float64)
                    target, _ = sf.clamp(ramp(q_ramp, goal, t - sf.damping_s, sf.ramp_s),
                                         q, dq, c.kp, c.kd)
                    self.send(target, c.kp, c.kd)
                else:
                    phase = "policy"
                    label = self.label(k, operator)
                    obs = self.builder.build(ObservationInputs(self.state_data(s), k,
                                                               last_action, label))
                    action = self.policy(obs)
                    target = targets_from_action(c, action)
                    safe, clamped = sf.clamp(target, q, dq, c.kp, c.kd)
                    cmd = self.send(safe, c.kp, c.kd)
                    log = self.log
                    log.tick.append(int(s.tick))
                    log.seq.append(self.seq)
                    log.frame.append(k)
                    log.label.append(np.zeros(0) if label is None else label)
                    log.targets.append(target)
                    log.sent.append(np.array([cmd.motor_cmd[i].q for i in self.motor],
                                             np.float32))
                    log.clamped += int(clamped.any())
                    last_action = action
                    k += 1
                if on_tick is not None:
                    on_tick(phase)
                ahead = start + tick * dt - time.perf_counter()
                if ahead > 0:
                    time.sleep(ahead)
        except KeyboardInterrupt:
            self.damp_and_stop()
            return "interrupted"
