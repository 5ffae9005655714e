"""Physics facts of the simulation layer with the real backend (mujoco-warp on warp's CPU
device): small box scenes built from raw MJCF, and the G1 scene under PD."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from contactmimic.errors import ContactMimicError, SimulationBufferOverflowError
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.contact_reduction import attach_reducer
from contactmimic.sim.contact_sensors import (
    ContactPair,
    ContactSensor,
    ContactSensorCfg,
    contact_sensor_slots,
)
from contactmimic.sim.robot import GAIN_RTOL, RobotView, check_robot_gains, robot_model
from contactmimic.sim.scene import SceneCfg, compile_scene
from contactmimic.sim.simulator import SimCfg, Simulator

G = 9.81
HALF = 0.1  # box half size (m)
MASS = 2.0  # box mass (kg)
STEPS_PER_S = 50  # control steps per second: 0.005 s x decimation 4


def boxes_xml(positions: list[tuple[float, float, float]]) -> str:
    """Floor + one free box (half size HALF, mass MASS) per position; same solver options
    as the robot scenes so the compiled kernels are shared between tests."""
    bodies = "\n".join(
        f"""
    <body name="box{i}" pos="{x} {y} {z}">
      <freejoint name="box{i}_free"/>
      <geom name="box{i}_geom" type="box" size="{HALF} {HALF} {HALF}" mass="{MASS}"
            friction="1 0.005 0.0001"/>
    </body>"""
        for i, (x, y, z) in enumerate(positions)
    )
    return f"""
<mujoco>
  <option timestep="0.005" iterations="10" ls_iterations="20"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" friction="1 0.005 0.0001"/>
    {bodies}
  </worldbody>
</mujoco>"""


def one_box_sim(z: float = 0.5, cfg: SimCfg | None = None) -> Simulator:
    mjm = mujoco.MjModel.from_xml_string(boxes_xml([(0.0, 0.0, z)]))
    return Simulator(mjm, num_worlds=2, device="cpu", cfg=cfg or SimCfg(decimation=4))


def run(sim: Simulator, steps: int) -> None:
    for _ in range(steps):
        sim.step()


def test_dropped_box_rests_at_half_height() -> None:
    sim = one_box_sim(z=0.5)
    run(sim, STEPS_PER_S)  # 1 s: lands after ~0.29 s, then settles
    z = sim.qpos[:, 2]
    assert torch.all((z - HALF).abs() < 0.005), z
    assert torch.all(sim.qvel[:, :3].norm(dim=-1) < 0.05)
    q = sim.qpos[:, 3:7]
    assert torch.all(q[:, 0].abs() > 0.999), "box tipped over"


def test_qpos_view_is_zero_copy() -> None:
    sim = one_box_sim(z=0.5)
    assert sim.qpos.data_ptr() == sim.wp_data.qpos.ptr
    assert sim.qvel.data_ptr() == sim.wp_data.qvel.ptr
    sim.qpos[1, 2] = 1.0  # world 1 starts 0.5 m higher than world 0
    sim.qvel[0, 0] = 0.3  # and world 0 drifts along x
    steps = 10  # 0.2 s: both still in free fall (world 0 lands at ~0.29 s)
    run(sim, steps)
    t = steps * sim.control_dt
    drop = 0.5 * G * t * t
    z = sim.qpos[:, 2]
    assert z[0].item() == pytest.approx(0.5 - drop, abs=0.01)
    assert z[1].item() == pytest.approx(1.0 - drop, abs=0.01)
    assert (z[1] - z[0]).item() == pytest.approx(0.5, abs=1e-4)
    assert sim.qpos[0, 0].item() == pytest.approx(0.3 * t, abs=1e-3)
    assert sim.qpos[1, 0].item() == pytest.approx(0.0, abs=1e-6)
    # ... and the physics kept going from the written states: both rest on the floor later.
    run(sim, 2 * STEPS_PER_S)
    assert torch.all((sim.qpos[:, 2] - HALF).abs() < 0.005)


def test_per_world_friction_changes_sliding_distance() -> None:
    sim = one_box_sim(z=HALF, cfg=SimCfg(decimation=4, per_world_fields=("geom_friction",)))
    friction = sim.model_field("geom_friction")
    assert friction.shape == (2, sim.mj_model.ngeom, 3)
    mu = (0.2, 0.8)
    friction[0, :, 0] = mu[0]  # floor and box: MuJoCo takes the larger of the two
    friction[1, :, 0] = mu[1]
    v0 = 1.5
    sim.qvel[:, 0] = v0
    run(sim, STEPS_PER_S)  # 1 s: both have stopped (low friction stops at ~0.76 s)
    x = sim.qpos[:, 0]
    expected = [v0 * v0 / (2.0 * m * G) for m in mu]  # 0.57 m and 0.14 m
    assert x[0] > x[1] + 0.2, x
    assert x[0].item() == pytest.approx(expected[0], rel=0.1)
    assert x[1].item() == pytest.approx(expected[1], rel=0.1)
    assert torch.all(sim.qvel[:, 0].abs() < 0.05), "boxes should have stopped"


def box_grid(z: float) -> list[tuple[float, float, float]]:
    return [(0.3 * i, 0.3 * j, z) for i in range(4) for j in range(2)]  # 8 boxes


def shrink_until_overflow(field: str, sizes: tuple[int, ...], physics: str = "mujoco-warp",
                          **fixed: int) -> tuple[int, str]:
    """Halve one buffer (``SimCfg.<field>``) of the 8-box scene until a second of physics
    overflows it; returns the size that overflowed and the error's message. mujoco-warp's
    overflow bits by default (MuJoCo's C library has no constraint buffer to overflow: its
    ``MjData`` arena holds them; its contacts overflow the shared buffer on the way back)."""
    # 5 mm above the floor: no contact at start, 8 boxes x 4 points once they land
    mjm = mujoco.MjModel.from_xml_string(boxes_xml(box_grid(HALF + 0.005)))
    for size in sizes:
        cfg = SimCfg(decimation=4, overflow_check_interval=1, physics=physics,
                     **{field: size}, **fixed)
        sim = Simulator(mjm, num_worlds=2, device="cpu", cfg=cfg)
        try:
            run(sim, 10)  # lands within ~0.03 s; checked after every control step
        except SimulationBufferOverflowError as exc:
            assert isinstance(exc, ContactMimicError)
            return size, str(exc)
    raise AssertionError(f"{field} never overflowed at {sizes}")


def test_contact_buffer_overflow_names_the_contact_setting() -> None:
    size, msg = shrink_until_overflow("contacts_per_world", (32, 16, 8),
                                      constraints_per_world=512)
    assert size == 16  # 32 contacts once landed: 32 holds them, 16 does not
    assert "\n" not in msg and msg.startswith("mujoco-warp buffer overflow: ")
    assert "(naconmax) exceeded with 16 contacts and 512 constraint rows per world" in msg
    assert "raise SimCfg.contacts_per_world (cm-train --contacts-per-world N) and" in msg
    assert "constraints_per_world" not in msg


def test_contact_buffer_overflow_with_mujoco_physics_names_the_contact_setting() -> None:
    size, msg = shrink_until_overflow("contacts_per_world", (32, 16, 8), physics="mujoco")
    assert size == 16  # the same buffer as mujoco-warp's: 32 contacts a world overflow it
    assert "\n" not in msg and msg.startswith("contact buffer overflow: ")
    assert "64 contacts in 2 worlds but the buffer holds 32 (16 per world)" in msg
    assert "raise SimCfg.contacts_per_world (cm-train --contacts-per-world N) and" in msg


def test_constraint_buffer_overflow_names_the_constraint_setting() -> None:
    size, msg = shrink_until_overflow("constraints_per_world", (128, 64),
                                      contacts_per_world=64)
    assert size == 64  # 32 contacts x 4 pyramid rows = 128 rows
    assert "\n" not in msg and msg.startswith("mujoco-warp buffer overflow: ")
    assert "constraint rows (njmax)" in msg and "(naconmax)" not in msg
    assert "with 64 contacts and 64 constraint rows per world" in msg
    assert "raise SimCfg.constraints_per_world (cm-train --constraints-per-world N)" in msg
    assert "contacts_per_world" not in msg


def test_overflow_in_initial_state_raises_one_line_error() -> None:
    mjm = mujoco.MjModel.from_xml_string(boxes_xml(box_grid(HALF - 0.001)))  # touching
    cfg = SimCfg(contacts_per_world=2, constraints_per_world=8)
    with pytest.raises(SimulationBufferOverflowError) as info:
        Simulator(mjm, num_worlds=2, device="cpu", cfg=cfg)
    msg = str(info.value)
    assert "\n" not in msg
    assert "initial state has 32 contacts" in msg
    assert "SimCfg.contacts_per_world" in msg


def test_auto_sized_buffers_do_not_overflow() -> None:
    mjm = mujoco.MjModel.from_xml_string(boxes_xml(box_grid(HALF - 0.001)))
    sim = Simulator(mjm, num_worlds=2, device="cpu", cfg=SimCfg(overflow_check_interval=1))
    run(sim, 5)  # raises if anything overflowed
    sim.check_overflow()


def test_contact_sensor_reads_weight() -> None:
    mjm = mujoco.MjModel.from_xml_string(boxes_xml([(0.0, 0.0, 0.35)]))
    sim = Simulator(mjm, num_worlds=2, device="cpu", cfg=SimCfg(decimation=4))
    cfg = ContactSensorCfg((ContactPair(name="box/floor", body="box0", other="floor"),))
    view = ContactSensor("box", cfg, attach_reducer(sim, contact_sensor_slots(mjm, "box", cfg)))
    assert view.pair_names == ("box/floor",) and view.bodies == ("box0",)
    assert torch.all(view.force_magnitude() == 0.0)  # before the first step
    for _ in range(5):  # 0.1 s: 0.05 m of the 0.25 m fall
        sim.step()
        assert torch.all(view.force_magnitude() == 0.0)
    run(sim, STEPS_PER_S)
    f = view.force_magnitude()
    assert f.shape == (2, 1)
    assert torch.allclose(f, torch.full_like(f, MASS * G), rtol=0.05), f
    fz = view.force()[..., 2]  # the box presses down on the floor with its weight
    assert torch.allclose(fz, torch.full_like(fz, -MASS * G), rtol=0.05), fz


def test_contact_sensor_of_unknown_body_or_slot_raises() -> None:
    mjm = mujoco.MjModel.from_xml_string(boxes_xml([(0.0, 0.0, 0.5)]))
    sim = Simulator(mjm, num_worlds=2, device="cpu", cfg=SimCfg(decimation=4))
    unknown = ContactSensorCfg((ContactPair("nope", "no_such_body", "floor"),))
    with pytest.raises(ContactMimicError, match="not in the scene"):
        contact_sensor_slots(mjm, "box", unknown)
    cfg = ContactSensorCfg((ContactPair(name="box/floor", body="box0", other="floor"),))
    forces = attach_reducer(sim, contact_sensor_slots(mjm, "box", cfg))
    with pytest.raises(ContactMimicError, match="not reduced here"):
        ContactSensor("box", ContactSensorCfg((ContactPair("nope", "box0", "floor"),)), forces)
    with pytest.raises(ContactMimicError, match=r"pairs \['a'\] are named more than once"):
        ContactSensorCfg((ContactPair("a", "box0", "floor"), ContactPair("a", "box1", "floor")))


def test_a_scene_without_robot_is_one_clear_line() -> None:
    with pytest.raises(ContactMimicError, match=r"^the scene has no robot; set SceneCfg.robot "
                       r"\(e.g. contactmimic.robots.g1.robot_cfg\(\)\)$"):
        compile_scene(SceneCfg())


def test_robot_gains_are_checked_against_the_compiled_mjcf() -> None:
    """The G1's RobotCfg gains are the constants' doubles: none is the MJCF's 9-digit number
    bit for bit, all agree within GAIN_RTOL; a cfg gain off by 1 % is one line naming the
    joint, the MJCF's value and the cfg's."""
    robot = robot_cfg()
    m = compile_scene(SceneCfg(robot=robot))  # checks the gains
    act = [m.actuator(j).id for j in robot.joint_names]
    kp, kd = m.actuator_gainprm[act, 0], -m.actuator_biasprm[act, 2]
    assert not np.any(kp == np.array(robot.kp)) and not np.any(kd == np.array(robot.kd))
    np.testing.assert_allclose(kp, robot.kp, rtol=GAIN_RTOL, atol=0)
    np.testing.assert_allclose(kd, robot.kd, rtol=GAIN_RTOL, atol=0)
    check_robot_gains(m, robot)
    knee = robot.joint_names.index("left_knee_joint")
    for field, values in (("kp", robot.kp), ("kd", robot.kd), ("effort", robot.effort)):
        bad = list(values)
        bad[knee] *= 1.01
        with pytest.raises(ContactMimicError) as err:
            check_robot_gains(m, dataclasses.replace(robot, **{field: tuple(bad)}))
        msg = str(err.value)
        assert "\n" not in msg and msg.startswith("joint 'left_knee_joint': the MJCF ")
        assert f"gives {field} " in msg and f"RobotCfg.{field} {bad[knee]!r}" in msg
    with pytest.raises(ContactMimicError, match=r"RobotCfg.kp has 28 values for 29 joints"):
        dataclasses.replace(robot, kp=robot.kp[:-1])


def test_robot_model_is_the_robot_s_mjcf_compiled_once() -> None:
    robot = robot_cfg()
    m = robot_model(robot)
    assert robot_model(robot_cfg()) is m
    assert m.njnt == 1 + len(robot.joint_names) and m.body(robot.anchor_body).id > 0


def test_g1_stands_under_pd_at_default_pose() -> None:
    """Position servos at the default pose hold the stand keyframe for 0.75 s, and the
    batched mujoco-warp worlds follow C MuJoCo. (Pure PD at these gains tips forward at
    ~1.1 s, see the xfail in test_g1_model.py, so 2 s would test the gains, not the sim.)"""
    mjm = compile_scene(SceneCfg(robot=robot_cfg()))
    sim = Simulator(mjm, num_worlds=2, device="cpu", cfg=SimCfg(decimation=4))
    robot = RobotView(sim, g1.JOINT_NAMES, "pelvis")
    # starts from the "stand" keyframe
    assert torch.allclose(robot.root_pos_w[:, 2], torch.tensor(g1.DEFAULT_ROOT_HEIGHT))
    default = torch.tensor(g1.DEFAULT_JOINT_POS).expand(2, -1)
    robot.set_joint_targets(default)
    steps = round(0.75 / sim.control_dt)
    run(sim, steps)
    assert torch.isfinite(sim.qpos).all()
    assert torch.all(robot.root_pos_w[:, 2] > 0.65), robot.root_pos_w
    up = -robot.projected_gravity_b[:, 2]  # cos(tilt) of the pelvis
    assert torch.all(up > 0.9), up
    sim.check_overflow()  # the auto-sized buffers hold a standing G1

    d = mujoco.MjData(mjm)  # C MuJoCo reference
    mujoco.mj_resetDataKeyframe(mjm, d, 0)
    d.ctrl[robot.actuator_idx.numpy()] = g1.DEFAULT_JOINT_POS
    for _ in range(steps * sim.cfg.decimation):
        mujoco.mj_step(mjm, d)
    ref = torch.as_tensor(d.qpos[:3], dtype=torch.float32).expand(2, -1)
    assert torch.allclose(robot.root_pos_w, ref, atol=1e-3), (robot.root_pos_w, ref)
