"""The safety of a run on the robot: the limits are the robot config's, the clamps keep
targets inside the soft joint limits and the PD torque inside the effort, the ramp ends on
the first pose, and the twin's motor drivers damp when commands stop for 50 ms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the DDS extra (pip install 'contactmimic[deploy]')")

from contactmimic.deploy.contract import parse_contract
from contactmimic.deploy.episode import OnnxPolicy
from contactmimic.deploy.safety import JOINT_LIMIT_FACTOR, g1_safety, ramp
from contactmimic.deploy.twin import Twin, TwinCfg
from contactmimic.deploy.unitree_hg import LowCmd_, MotorCmd_, lowcmd_crc
from contactmimic.motion.clip import load_clip
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.robot import RobotCfg, robot_model

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "policies" / "Sit-And-Squat"


@pytest.fixture(scope="module")
def contract():  # type: ignore[no-untyped-def]
    return parse_contract(OnnxPolicy(SHIPPED / "policy.onnx").metadata)


def test_limits_are_the_robot_config_s(contract) -> None:  # type: ignore[no-untyped-def]
    cfg = robot_cfg()
    safety = g1_safety(contract)
    assert RobotCfg.__dataclass_fields__["soft_joint_limit_factor"].default == JOINT_LIMIT_FACTOR
    assert cfg.soft_joint_limit_factor == JOINT_LIMIT_FACTOR
    np.testing.assert_array_equal(safety.effort, cfg.effort)
    np.testing.assert_array_equal(safety.damping_kd, cfg.kd)
    m = robot_model(cfg)
    lo, hi = (m.jnt_range[[m.joint(j).id for j in cfg.joint_names]].T)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * cfg.soft_joint_limit_factor
    np.testing.assert_allclose(safety.joint_pos_limits, np.stack((mid - half, mid + half), 1))


def test_clamps_keep_position_and_torque_inside(contract) -> None:  # type: ignore[no-untyped-def]
    safety = g1_safety(contract)
    rng = np.random.default_rng(0)
    n = contract.num_joints
    q = rng.uniform(*safety.joint_pos_limits.T)
    dq = rng.normal(0.0, 2.0, n)
    wild = q + rng.normal(0.0, 3.0, n)
    out, changed = safety.clamp(wild, q, dq, contract.kp, contract.kd)
    assert changed.any()
    assert (out >= safety.joint_pos_limits[:, 0] - 1e-12).all()
    assert (out <= safety.joint_pos_limits[:, 1] + 1e-12).all()
    tau = contract.kp * (out - q) - contract.kd * dq
    inside = (out > safety.joint_pos_limits[:, 0]) & (out < safety.joint_pos_limits[:, 1])
    assert (np.abs(tau[inside]) <= safety.effort[inside] + 1e-9).all()
    tame = q + 0.01
    same, changed = safety.clamp(tame, q, np.zeros(n), contract.kp, contract.kd)
    np.testing.assert_array_equal(same[~changed], tame[~changed])


def test_ramp_goes_from_the_measured_pose_to_the_first_one() -> None:
    a, b = np.zeros(3), np.array([1.0, -2.0, 0.5])
    np.testing.assert_array_equal(ramp(a, b, 0.0, 3.0), a)
    np.testing.assert_allclose(ramp(a, b, 1.5, 3.0), b / 2)
    np.testing.assert_array_equal(ramp(a, b, 5.0, 3.0), b)


def test_twin_damps_when_commands_stop() -> None:
    twin = Twin(SHIPPED / "scene.xml", load_clip(REPO / "data/humoto_clips/sit_and_squat.npz"),
                TwinCfg(band_s=0.0))
    twin.physics_step()
    assert twin.damping  # before the first command
    q = twin.data.qpos[twin.qadr].copy()
    cmd = LowCmd_(motor_cmd=[MotorCmd_(mode=1, q=float(v), kp=100.0, kd=2.0) for v in q]
                  + [MotorCmd_() for _ in range(35 - len(q))], reserve=[1, 0, 0, 0])
    cmd.crc = lowcmd_crc(cmd)
    twin.receive([cmd])
    for _ in range(50):
        twin.physics_step()
        assert not twin.damping
    twin.physics_step()
    twin.physics_step()
    assert twin.damping  # more than 50 ms without a command
    state = twin.low_state()
    assert state.motor_state[0].mode == 0
    bad = LowCmd_(reserve=[2, 0, 0, 0], crc=cmd.crc)
    twin.receive([bad])
    assert twin.stats.crc_errors == 1 and twin.stats.received == 1
