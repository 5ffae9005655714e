"""The code blocks of docs/contact_terms.md and docs/objects.md as they stand: a new
contact reward is one function plus one config entry, a contact sensor is one entry of the
scene config, and an entity's contacts are its columns of the scene's. Each runs in
Sit-And-Squat (one object) and Pick-Box-From-Table (a fixed table and a free box), its
values checked against hand counts."""

from __future__ import annotations

import pytest
import torch
from doc_examples import (
    DOC_TASKS,
    HELD_CONTACTS,
    doc_env,
    hold_reference,
    page_namespace,
    start_worlds,
    task_contact_frame,
)

FEET = ("left_ankle_roll_link", "right_ankle_roll_link")


def hand_count(target: torch.Tensor, force: torch.Tensor, max_force: float) -> list[float]:
    """The rule of gentle_contact's docstring, counted pair by pair."""
    out = []
    for w in range(target.shape[0]):
        commanded = gentle = 0
        for b in range(target.shape[1]):
            for p in range(target.shape[2]):
                if target[w, b, p] > 0.5:
                    commanded += 1
                    gentle += int(1.0 < float(force[w, b, p]) < max_force)
        out.append(gentle / commanded if commanded else 1.0)
    return out


@pytest.mark.parametrize("task", DOC_TASKS)
def test_new_contact_term_with_one_config_line(task: str) -> None:
    env = doc_env(task)
    assert env.reward_manager.names.count("gentle_contact") == 1
    cmd = env.command_manager.get_term("motion")
    # the scene's contact columns are the labels' columns, one object or two
    assert env.scene.contacts.part_names == cmd.part_names
    # worlds 0 and 3 on the task's contact, world 1 there commanded off, world 2 standing
    frame = task_contact_frame(cmd)
    start_worlds(env, task, [(frame, False), (frame, True), (0, False), (frame, False)])
    i = env.reward_manager.names.index("gentle_contact")
    seen: set[float] = set()
    for _ in range(6):
        target = cmd.target_labels.clone()  # what this step's rewards score
        assert target[[0, 3]].sum((1, 2)).min() > 0  # worlds 0 and 3 have contacts commanded
        env.step(hold_reference(env))
        value = env.reward_manager.step_values[i] / (0.5 * env.step_dt)
        expected = hand_count(target, env.scene.contacts.force(), 200.0)
        assert torch.allclose(value, torch.tensor(expected), atol=1e-6), (value, expected)
        seen.update(round(v, 3) for v in expected)
    assert 1.0 in seen  # nothing commanded (worlds 1, 2) counts as 1


@pytest.mark.parametrize("task", DOC_TASKS)
def test_a_contact_sensor_declared_in_the_scene_config(task: str) -> None:
    env = doc_env(task)
    sensor = env.scene.sensors["feet_floor"]
    assert list(env.scene.sensors) == ["floor_contacts", "feet_floor"]
    assert sensor.pair_names == tuple(f"{b}/floor" for b in FEET) and sensor.bodies == FEET
    start_worlds(env, task, [(0, False)] * env.num_envs)  # standing on the first frame
    i = env.reward_manager.names.index("feet_on_floor")
    for _ in range(3):
        env.step(hold_reference(env))
        value = env.reward_manager.step_values[i] / (0.1 * env.step_dt)
        force = sensor.force_magnitude()
        by_hand = [sum(float(f) > 1.0 for f in world) for world in force]
        assert value.tolist() == by_hand
    assert by_hand == [2] * env.num_envs  # standing: both feet on the floor
    fz = sensor.force()[..., 2]  # the feet press down on the floor
    assert (fz < -1.0).all(), fz


@pytest.mark.parametrize("task", DOC_TASKS)
def test_an_entity_reads_its_columns_of_the_scene_contacts(task: str) -> None:
    ns = page_namespace("objects.md")
    env = doc_env(task)
    cmd = env.command_manager.get_term("motion")
    start_worlds(env, task, [(task_contact_frame(cmd), False)] * env.num_envs)
    contacts = env.scene.contacts
    wrists = [contacts.contact_bodies.index(b) for b in ns["WRISTS"]]
    most = 0
    for _ in range(3):
        env.step(hold_reference(env))
        for name, obj in env.scene.objects.items():
            columns = contacts.part_mask([name])
            assert torch.equal(contacts.force()[..., columns], obj.force())
            assert torch.equal(contacts.distance()[..., columns], obj.distance())
            on = ns["wrists_on"](env, name)
            assert torch.equal(on, ns["wrists_on_from_the_scene"](env, name))
            force = obj.force()
            by_hand = [sum(bool((force[w, b] > 1.0).any()) for b in wrists)
                       for w in range(env.num_envs)]
            assert on.tolist() == by_hand
            if name == cmd.object.name:
                most = max(most, *by_hand)
    if "left_wrist_yaw_link" in HELD_CONTACTS[task]:  # the box in both hands, at first
        assert most == 2
