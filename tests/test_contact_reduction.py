"""The contact reduction against MuJoCo's contact sensors, on one scene that has both: the
Sit-And-Squat chair scene with MuJoCo sensors measuring the same pairs as its contact
sensors and its object, the pelvis pressed on the seat and the feet on the floor (real
simulator, CPU)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.mdp import rewards
from contactmimic.registry import get_task
from contactmimic.sim.contact_reduction import (
    ContactSlot,
    GeomPairForceReducer,
    attach_reducer,
    body_geoms,
    geom_ids,
    slot_tables,
)
from contactmimic.sim.contact_sensors import (
    ContactPair,
    ContactSensorCfg,
    contact_sensor_editor,
    contact_sensor_force,
)
from contactmimic.sim.object_contacts import object_contact_pairs, object_slot_name
from contactmimic.sim.robot import robot_model
from contactmimic.sim.simulator import SimCfg, Simulator
from contactmimic.tasks.contact.mdp import contact_terms

PELVIS, SEAT = 0, 0  # CONTACT_BODIES[0] is the pelvis; the chair's first part is the seat
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
ATOL = 1e-3  # N: the same contacts summed in another order


def object_sensor_pairs(cfg: EnvCfg) -> tuple[ContactPair, ...]:
    (obj,) = cfg.scene.objects.values()
    return object_contact_pairs(robot_model(cfg.robot), obj, cfg.robot.contact_bodies,
                                cfg.robot.contact_geoms)


@pytest.fixture(scope="module")
def sensed_env() -> ManagerBasedRLEnv:
    """Sit-And-Squat (2 worlds, no pushes) with a second contact sensor, the feet on the
    floor, and, in the scene, one MuJoCo contact sensor per pair of both and per (geom
    owner, part geom) of the chair."""
    cfg = get_task("Sit-And-Squat").env_cfg()
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    cfg.terminations = {}
    feet = tuple(ContactPair(name=f"{b}/floor", body=b, other="floor") for b in FEET)
    cfg.scene.sensors["feet"] = ContactSensorCfg(feet)
    pairs = [p for sensor in cfg.scene.sensors.values() for p in sensor.pairs]
    sensors = contact_sensor_editor((*pairs, *object_sensor_pairs(cfg)))
    cfg.scene = dataclasses.replace(cfg.scene, editors=(*cfg.scene.editors, sensors))
    return ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")


def press_pelvis_on_seat(env: ManagerBasedRLEnv) -> None:
    """World 0 on a seated reference frame, world 1 the same with the chair removed."""
    cmd = env.command_manager.get_term("motion")
    seated = np.flatnonzero(cmd.clip.contact_labels[:, PELVIS, SEAT])
    frame = int(seated[len(seated) // 2])
    env.reset()
    for i, removed in enumerate((False, True)):
        cmd.start_episode(torch.arange(env.num_envs) == i, frame, removed=removed)
    env.refresh_after_state_write(torch.ones(env.num_envs, dtype=torch.bool))
    env.robot.set_joint_targets(cmd.joint_pos)
    for _ in range(5):  # 0.1 s: the pelvis settles onto the seat
        env.sim.step()


def test_fresh_env_reads_zero_force(sensed_env) -> None:
    # runs first in this module: nothing has stepped the env yet
    assert torch.all(sensed_env.contact_forces.latest_net_force == 0.0)
    assert torch.all(sensed_env.scene.contacts.force() == 0.0)
    assert torch.all(sensed_env.scene.sensors["feet"].force() == 0.0)


def test_reduction_matches_the_contact_sensors(sensed_env) -> None:
    env = sensed_env
    press_pelvis_on_seat(env)
    # sensor pairs: one MuJoCo sensor each, same direction convention (body on the floor)
    assert list(env.scene.sensors) == ["floor_contacts", "feet"]
    for sensor in env.scene.sensors.values():
        sensed = contact_sensor_force(env.mj_model, env.sim.sensordata, sensor.cfg.pairs)
        reduced = sensor.force()
        assert torch.allclose(reduced, sensed, atol=ATOL), (reduced - sensed).abs().max()
    # world 1 (chair removed) stands on its feet; world 0's seat carries the pressed pelvis
    # and thighs, its feet may hover a millimetre above the floor
    assert env.scene.sensors["feet"].pair_names == tuple(f"{b}/floor" for b in FEET)
    assert torch.all(env.scene.sensors["feet"].force_magnitude()[1] > 1.0)
    assert torch.all(env.scene.sensors["floor_contacts"].force_magnitude() == 0.0)

    # object slots: the vector sum of each slot's sensors (one per geom owner and part geom)
    (view,) = env.scene.objects.values()
    obj = view.cfg
    sensor_pairs = object_sensor_pairs(env.cfg)
    per_pair = contact_sensor_force(env.mj_model, env.sim.sensordata, sensor_pairs)
    expected = torch.zeros(env.num_envs, len(view.contact_bodies), len(view.part_names), 3)
    single = torch.zeros(len(view.contact_bodies), len(view.part_names), dtype=torch.long)
    for k, p in enumerate(sensor_pairs):
        _, body, _, part, _ = p.name.split("/")
        b, q = view.contact_bodies.index(body), view.part_names.index(part)
        expected[:, b, q] += per_pair[:, k]
        single[b, q] += 1
    slots = [
        env.contact_forces.slot_index(object_slot_name(obj, b, q))
        for b in view.contact_bodies
        for q in view.part_names
    ]
    vectors = env.contact_forces.latest_net_force[:, slots].view(expected.shape)
    assert torch.allclose(vectors, expected, atol=ATOL), (vectors - expected).abs().max()
    one = single == 1  # slots read by exactly one sensor, e.g. (pelvis, seat)
    assert one[PELVIS, SEAT]
    magnitude = view.force()
    assert torch.equal(env.scene.contacts.force(), magnitude)  # one object: its columns
    assert torch.allclose(magnitude[:, one], expected[:, one].norm(dim=-1), atol=ATOL)
    assert magnitude[0, PELVIS, SEAT] > 1.0, magnitude[0]
    touching = magnitude > 0.0
    assert touching[0].sum() >= 1 and not touching[1].any()  # the chair is gone in world 1
    assert torch.all(expected[1] == 0.0)


def test_a_term_reading_a_missing_sensor_is_one_line(sensed_env) -> None:
    message = r"no contact sensor 'hands' \(its sensors: floor_contacts, feet\); declare it in"
    with pytest.raises(ContactMimicError, match=message):
        rewards.undesired_contacts(sensed_env, sensor="hands")
    with pytest.raises(ContactMimicError, match=message):
        contact_terms.undesired_contacts_unless_commanded(sensed_env, "motion", sensor="hands")


def test_undesired_contacts_count_the_sensor_pairs_over_the_threshold(sensed_env) -> None:
    env = sensed_env
    press_pelvis_on_seat(env)
    feet = env.scene.sensors["feet"].force_magnitude()
    by_hand = torch.tensor([sum(float(f) > 1.0 for f in w) for w in feet])
    assert by_hand[1] == 2  # world 1 stands on both feet
    assert torch.equal(rewards.undesired_contacts(env, sensor="feet"), by_hand)
    # the pairs of bodies whose label is on do not count (the feet's are off: no chair
    # part under them)
    cmd = env.command_manager.get_term("motion")
    feet_on = torch.stack([cmd.contact_command[:, cmd.body_names.index(b)] > 0.5 for b in FEET], 1)
    unless = contact_terms.undesired_contacts_unless_commanded(env, "motion", sensor="feet")
    assert torch.equal(unless, ((feet > 1.0) & ~feet_on).float().sum(-1))


def box_sim() -> Simulator:
    """A body of two stacked boxes (``a`` below, ``b`` on top) on a floor; the solver
    options of the other box scenes, so the compiled kernels are shared."""
    xml = """
<mujoco>
  <option timestep="0.005" iterations="10" ls_iterations="20"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" friction="1 0.005 0.0001"/>
    <body name="box" pos="0 0 0.1"><freejoint/>
      <geom name="a" type="box" size="0.1 0.1 0.1" mass="2" friction="1 0.005 0.0001"/>
      <geom name="b" type="box" size="0.05 0.05 0.05" pos="0 0 0.15" mass="1"
            friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
</mujoco>"""
    mjm = mujoco.MjModel.from_xml_string(xml)
    return Simulator(mjm, num_worlds=2, device="cpu", cfg=SimCfg(decimation=4))


def test_a_geom_pair_in_two_slots_raises() -> None:
    sim = box_sim()
    floor, a, b = (sim.mj_model.geom(n).id for n in ("floor", "a", "b"))
    duplicate = [ContactSlot("box", (a, b), (floor,)), ContactSlot("top", (b,), (floor,))]
    with pytest.raises(ContactMimicError, match="in contact slots 'box' and 'top'"):
        GeomPairForceReducer(sim.mj_model, duplicate, sim)
    reversed_pair = [ContactSlot("box", (a,), (floor,)), ContactSlot("floor", (floor,), (a,))]
    with pytest.raises(ContactMimicError, match="in contact slots"):
        GeomPairForceReducer(sim.mj_model, reversed_pair, sim)
    with pytest.raises(ContactMimicError, match="on both sides"):
        GeomPairForceReducer(sim.mj_model, [ContactSlot("x", (a, floor), (floor,))], sim)


def test_reduction_sign_follows_the_slot_sides() -> None:
    sim = box_sim()
    floor, a = sim.mj_model.geom("floor").id, sim.mj_model.geom("a").id
    slots = [ContactSlot("box_on_floor", (a,), (floor,))]
    forces = attach_reducer(sim, slots)
    for _ in range(25):  # 0.5 s resting on the floor
        sim.step()
    weight = float(sim.mj_model.body("box").mass[0]) * 9.81  # 3 kg
    fz = forces.latest_net_force[:, 0, 2]
    assert torch.allclose(fz, torch.full_like(fz, -weight), rtol=0.05), fz  # box pushes down
    flipped = GeomPairForceReducer(sim.mj_model, [ContactSlot("floor_on_box", (floor,), (a,))], sim)
    assert torch.allclose(flipped.net_force(), -forces.net_force())


def test_contact_forces_off_until_enabled_and_enabling_drops_captured_graphs() -> None:
    sim = box_sim()
    with pytest.raises(ContactMimicError, match="enable_contact_forces"):
        sim.contact_force_w  # noqa: B018
    sim._graphs["step"] = object()  # stands for a CUDA graph captured without the forces
    sim.enable_contact_forces()
    assert not sim._graphs
    assert sim.contact_force_w.shape == (sim.naconmax, 6)
    assert torch.all(sim.contact_force_w == 0.0)  # before the first step


def torch_net_force(reducer: GeomPairForceReducer) -> torch.Tensor:
    """The reduction as torch computed it before its kernel: gathers and one ``index_add_``
    over the whole buffer, entries past ``nacon`` weighted 0 (the reference the kernel must
    match bit for bit on the CPU, where it adds in buffer order)."""
    c = reducer.contacts
    slot_of, sign_of = (torch.as_tensor(t.reshape(-1))
                        for t in slot_tables(reducer.ngeom, reducer.slots))
    geom = c.contact_geom.clamp(0, reducer.ngeom - 1)
    pair = geom[:, 0] * reducer.ngeom + geom[:, 1]
    live = torch.arange(c.naconmax, dtype=torch.int32) < c.nacon
    weight = sign_of[pair] * live
    row = (c.contact_worldid.clamp(0, reducer.num_worlds - 1) * reducer.num_slots
           + slot_of.clip(min=0)[pair])
    sums = torch.zeros(reducer.num_worlds * reducer.num_slots, 3)
    sums.index_add_(0, row, c.contact_force_w[:, :3] * weight.unsqueeze(1))
    return sums.view(reducer.num_worlds, reducer.num_slots, 3)


def test_the_kernel_matches_the_torch_reduction_bit_for_bit(sensed_env) -> None:
    env = sensed_env
    press_pelvis_on_seat(env)
    reducer = env.contact_forces
    sim = env.sim
    n = int(sim.nacon[0])
    assert n > 10 and (reducer.latest_net_force != 0).any(dim=-1).sum() >= 5
    # entries past nacon are stale: a slot's pair with a large force there counts for nothing
    slot_of, _ = slot_tables(reducer.ngeom, reducer.slots)
    geom = sim.contact_geom[:n].long()
    i = int(torch.nonzero(torch.as_tensor(slot_of)[geom[:, 0], geom[:, 1]] >= 0)[0])
    sim.contact_geom[n:] = sim.contact_geom[i]
    sim.contact_worldid[n:] = 0
    sim.contact_force_w[n:] = 1e6
    expected = torch_net_force(reducer)
    reduced = reducer.net_force().clone()
    assert torch.equal(reduced, expected)
    assert torch.equal(reducer.net_force(), expected)  # the sums start from zero each time


def test_the_kernel_matches_the_torch_reduction_on_mujoco_warps_buffer(
        warp_tracking_env: ManagerBasedRLEnv) -> None:
    """The buffer as mujoco-warp's own collision fills it (entries past ``nacon`` left from
    earlier steps), on the suite's shared env: its own slots and the feet on the floor, both
    orders."""
    env = warp_tracking_env
    sim = env.sim
    floor = geom_ids(sim.mj_model, ["floor"])
    left, right = (body_geoms(sim.mj_model, b) for b in FEET)
    feet = [ContactSlot("left/floor", left, floor), ContactSlot("floor/right", floor, right)]
    extra = GeomPairForceReducer(sim.mj_model, feet, sim)
    env.reset()
    gen = torch.Generator().manual_seed(3)
    for _ in range(4):
        env.step(torch.randn(env.num_envs, env.num_actions, generator=gen) * 0.5)
        reducer = env.contact_forces
        assert torch.equal(reducer.latest_net_force, torch_net_force(reducer))
        assert torch.equal(extra.net_force(), torch_net_force(extra))
        assert (extra.latest_net_force[:, :2].norm(dim=-1) > 1.0).any()  # feet on the floor
