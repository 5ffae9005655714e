"""The G1's twin for ``cm-deploy --dds`` (``cm-deploy-sim --dds``): C MuJoCo stepping the
shipped ``scene.xml`` at 1 kHz in real time, doing what the robot's motor drivers do with
each ``rt/lowcmd`` (``tau = kp (q* - q) + kd (dq* - dq) + tau_ff``, clamped to the motor's
effort, for the motors whose ``mode`` is 1), and publishing ``rt/lowstate`` from its sensors
(the IMU in the pelvis: orientation, gyroscope, accelerometer; the joint encoders).

Its watchdog: no valid command for ``watchdog_s`` (50 ms), and before the first, the
motors damp (kp 0). An elastic band holds the pelvis at its start pose for ``band_s`` after
the first command (the gantry a lab hangs the robot from, as Unitree's MuJoCo simulator
does), then lets go."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from contactmimic.deploy.dds import DdsLink, LinkStats
from contactmimic.deploy.unitree_hg import (
    NUM_MOTORS,
    IMUState_,
    LowCmd_,
    LowState_,
    MotorState_,
    lowcmd_crc,
    lowstate_crc,
)
from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip

IMU_SITE = "imu_in_pelvis"
MODE_MACHINE = 5
"""``LowState_.mode_machine`` the twin reports (the controller echoes it in each command)."""


@dataclass(frozen=True)
class TwinCfg:
    physics_hz: float = 1000.0
    state_every: int = 2
    """Physics steps per published low state (2: 500 Hz, the G1's rate)."""
    watchdog_s: float = 0.05
    band_s: float = 3.0
    """How long the band holds the pelvis after the first command (0: no band)."""
    band_kp: float = 4000.0
    band_kd: float = 400.0


@dataclass
class TwinLog:
    """Per published state: its tick and the full MuJoCo state it was read from."""

    tick: list[int] = field(default_factory=list)
    qpos: list[np.ndarray] = field(default_factory=list)
    """The state the sensors read (before the physics step that ends with the message)."""
    qvel: list[np.ndarray] = field(default_factory=list)
    commanded_q: list[np.ndarray] = field(default_factory=list)
    """The targets of the command applied when the state was read (nan: damping)."""
    command_seq: list[int] = field(default_factory=list)
    command_q: list[np.ndarray] = field(default_factory=list)
    """Every valid command received: its sequence number and joint targets."""


def twin_model(scene: Path, joints: tuple[str, ...]) -> mujoco.MjModel:
    """``scene`` with the IMU's and the encoders' sensors added and torque-passthrough
    actuators (the motor drivers' PD is the twin's)."""
    try:
        spec = mujoco.MjSpec.from_file(str(scene))
    except ValueError as exc:
        raise ContactMimicError(f"scene {scene} does not load in MuJoCo "
                                f"({str(exc).splitlines()[0]})") from exc
    site = mujoco.mjtObj.mjOBJ_SITE
    for kind, name in ((mujoco.mjtSensor.mjSENS_FRAMEQUAT, "imu_quat"),
                       (mujoco.mjtSensor.mjSENS_GYRO, "imu_gyro"),
                       (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "imu_acc")):
        spec.add_sensor(name=name, type=kind, objname=IMU_SITE, objtype=site)
    joint = mujoco.mjtObj.mjOBJ_JOINT
    for j in joints:
        spec.add_sensor(name=f"{j}_pos", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objname=j,
                        objtype=joint)
        spec.add_sensor(name=f"{j}_vel", type=mujoco.mjtSensor.mjSENS_JOINTVEL, objname=j,
                        objtype=joint)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ContactMimicError(f"scene {scene} has no G1 to drive "
                                f"({str(exc).splitlines()[0]})") from exc
    for a in range(model.nu):
        model.actuator_gainprm[a] = 0.0
        model.actuator_gainprm[a, 0] = 1.0
        model.actuator_biasprm[a] = 0.0
        model.actuator_ctrllimited[a] = 0
        model.actuator_forcelimited[a] = 0
    return model


class Twin:
    """The robot side of the link: ``step_commands`` with what arrived, ``physics_step``,
    ``low_state`` every ``state_every`` steps."""

    def __init__(self, scene: Path, clip: MotionClip, cfg: TwinCfg | None = None) -> None:
        from contactmimic.robots.g1 import constants

        self.cfg = cfg = cfg or TwinCfg()
        self.joints = tuple(constants.JOINT_NAMES)
        self.effort = np.array(constants.EFFORT)
        self.damping_kd = np.array(constants.KD)
        self.model = m = twin_model(scene, self.joints)
        m.opt.timestep = 1.0 / cfg.physics_hz
        self.data = d = mujoco.MjData(m)
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
        self.qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self.dadr = np.array([m.jnt_dofadr[j] for j in jids])
        self.act = np.array([next(a for a in range(m.nu) if m.actuator_trnid[a, 0] == j)
                             for j in jids])
        self.sensor = {m.sensor(i).name: (int(m.sensor_adr[i]), int(m.sensor_dim[i]))
                       for i in range(m.nsensor)}
        self.pos_sensor = np.array([self.sensor[f"{j}_pos"][0] for j in self.joints])
        self.vel_sensor = np.array([self.sensor[f"{j}_vel"][0] for j in self.joints])
        self.pd = np.zeros((6, len(self.joints)))
        self.pelvis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, constants.ROOT_BODY)
        self._place(clip)
        self.band_pos = d.xpos[self.pelvis].copy()
        self.band_quat = d.xquat[self.pelvis].copy()
        self.command: LowCmd_ | None = None
        self.command_time = -np.inf
        self.first_command_time: float | None = None
        self.steps = 0
        self.stats = LinkStats()
        self.torque = np.zeros(len(self.joints))
        self.damping = True
        self.sensed_qpos, self.sensed_qvel = self.data.qpos.copy(), self.data.qvel.copy()

    def _place(self, clip: MotionClip) -> None:
        """The robot on the clip's first frame, the object where the clip has it."""
        m, d = self.model, self.data
        if list(clip.joint_names) != list(self.joints):
            raise ContactMimicError("the clip's joints are not the G1's motors in order")
        root = int(m.jnt_qposadr[m.body_jntadr[self.pelvis]])
        d.qpos[root:root + 3] = clip.root_pos[0]
        d.qpos[root + 3:root + 7] = clip.root_quat[0]
        d.qpos[self.qadr] = clip.joint_pos[0]
        if clip.object_pose is not None and clip.object_name:
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, clip.object_name)
            if b >= 0 and m.body_mocapid[b] >= 0:
                d.mocap_pos[m.body_mocapid[b]] = clip.object_pose[0, :3]
                d.mocap_quat[m.body_mocapid[b]] = clip.object_pose[0, 3:7]
            elif b >= 0 and m.body_jntadr[b] >= 0:
                q = int(m.jnt_qposadr[m.body_jntadr[b]])
                d.qpos[q:q + 7] = clip.object_pose[0, :7]
        mujoco.mj_forward(m, d)

    @property
    def time_s(self) -> float:
        return self.steps / self.cfg.physics_hz

    def receive(self, commands: list[LowCmd_], log: TwinLog | None = None) -> None:
        """Take the commands that arrived: each CRC-checked (a bad one is dropped and
        counted), sequence-counted by ``reserve[0]``; the newest valid one is applied."""
        for cmd in commands:
            if lowcmd_crc(cmd) != cmd.crc:
                self.stats.crc_errors += 1
                continue
            self.stats.count(int(cmd.reserve[0]))
            self.command, self.command_time = cmd, self.time_s
            mc = cmd.motor_cmd[:len(self.joints)]
            self.pd = np.array([(m.mode == 1, m.q, m.dq, m.kp, m.kd, m.tau) for m in mc],
                               dtype=np.float64).T
            if log is not None:
                log.command_seq.append(int(cmd.reserve[0]))
                log.command_q.append(self.pd[1].copy())
            if self.first_command_time is None:
                self.first_command_time = self.time_s

    def physics_step(self) -> None:
        m, d = self.model, self.data
        q, dq = d.qpos[self.qadr], d.qvel[self.dadr]
        stale = self.command is None or self.time_s - self.command_time > self.cfg.watchdog_s
        self.damping = stale
        if stale or self.command is None:
            tau = -self.damping_kd * dq
        else:
            on, q_t, dq_t, kp, kd, tau_ff = self.pd
            tau = on * (kp * (q_t - q) + kd * (dq_t - dq) + tau_ff)
        self.torque = np.clip(tau, -self.effort, self.effort)
        d.ctrl[self.act] = self.torque
        d.xfrc_applied[self.pelvis] = self._band()
        self.sensed_qpos, self.sensed_qvel = d.qpos.copy(), d.qvel.copy()
        mujoco.mj_step(m, d)  # its sensors read the state before the step: the sensed one
        self.steps += 1

    def _band(self) -> np.ndarray:
        first = self.first_command_time
        held = self.cfg.band_s > 0 and (first is None or self.time_s - first < self.cfg.band_s)
        if not held:
            return np.zeros(6)
        d, b = self.data, self.pelvis
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
        force = self.cfg.band_kp * (self.band_pos - d.xpos[b]) - self.cfg.band_kd * vel[3:]
        err = np.zeros(3)
        mujoco.mju_subQuat(err, self.band_quat, d.xquat[b])
        torque = 0.1 * self.cfg.band_kp * err - 0.1 * self.cfg.band_kd * vel[:3]
        return np.concatenate((force, torque))

    def _sensor(self, name: str) -> list[float]:
        adr, dim = self.sensor[name]
        return [float(v) for v in self.data.sensordata[adr:adr + dim]]

    def low_state(self) -> LowState_:
        """The low state of now, from the sensors; ``tick``: milliseconds of twin time."""
        mode = 0 if self.damping else 1
        sd = self.data.sensordata
        motors = [MotorState_(mode=mode, q=q, dq=dq, tau_est=tau) for q, dq, tau in zip(
            sd[self.pos_sensor].tolist(), sd[self.vel_sensor].tolist(), self.torque.tolist(),
            strict=True)]
        motors += [MotorState_() for _ in range(NUM_MOTORS - len(motors))]
        quat = self._sensor("imu_quat")
        w, x, y, z = quat
        rpy = [float(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))),
               float(np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))),
               float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))]
        state = LowState_(mode_machine=MODE_MACHINE,
                          tick=round(self.time_s * 1000.0),
                          imu_state=IMUState_(quat, self._sensor("imu_gyro"),
                                              self._sensor("imu_acc"), rpy, 25),
                          motor_state=motors)
        state.crc = lowstate_crc(state)
        return state


def run_realtime(twin: Twin, link: DdsLink, duration_s: float | None, log: TwinLog | None,
                 stop: Callable[[], bool] | None = None) -> dict[str, float]:
    """Step ``twin`` in real time, exchanging messages over ``link`` until ``duration_s``
    (twin time) or ``stop()``; returns the timing and the link's counts."""
    dt = 1.0 / twin.cfg.physics_hz
    start = time.perf_counter()
    late = 0
    while duration_s is None or twin.time_s < duration_s:
        if stop is not None and stop():
            break
        twin.receive(link.take_all(), log)
        twin.physics_step()
        if twin.steps % twin.cfg.state_every == 0:
            state = twin.low_state()
            link.write(state)
            if log is not None:
                log.tick.append(int(state.tick))
                log.qpos.append(twin.sensed_qpos)
                log.qvel.append(twin.sensed_qvel)
                cmd = twin.command
                log.commanded_q.append(
                    np.full(len(twin.joints), np.nan) if twin.damping or cmd is None else
                    np.array([cmd.motor_cmd[i].q for i in range(len(twin.joints))]))
        ahead = start + twin.steps * dt - time.perf_counter()
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -0.01:
            late += 1
    wall = time.perf_counter() - start
    return {"sim_s": twin.time_s, "wall_s": wall, "realtime_factor": twin.time_s / wall,
            "late_steps": late, **twin.stats.as_dict()}
