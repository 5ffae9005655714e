"""The library finds a task's command terms by what they provide (``managers/
command_protocols.py``), reads its key joint from ``TaskSpec.key_joint`` and the deploy
contract's kinds and failure thresholds from what the terms declare: no library code names
a command or imports a family."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.managers.command_protocols import (
    ContactReference,
    MotionSetCommand,
    ReferenceCommand,
    class_may_provide,
)
from contactmimic.mdp import observations, terminations
from contactmimic.registry import get_task
from contactmimic.rl.deploy_terms import (
    deploy_failure,
    deploy_observation,
    failure_fields,
    observation_kind,
)
from contactmimic.rl.on_off_check import require_contact_task
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand
from contactmimic.tasks.contact.mdp.multi_motion_command import MultiMotionCommand
from contactmimic.tasks.tracking.mdp import observations as motion_obs
from contactmimic.tasks.tracking.mdp import terminations as motion_terminations
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand

CONTACT_TASK = "Sit-And-Squat"


@pytest.fixture(scope="module")
def contact_env() -> Iterator[ManagerBasedRLEnv]:
    torch.manual_seed(0)
    spec = get_task(CONTACT_TASK)
    env = spec.make_env(spec.env_cfg(), num_envs=2, device="cpu")
    yield env
    env.close()


def test_a_tracking_task_provides_a_reference_and_no_contacts(tracking_env) -> None:
    cm = tracking_env.command_manager
    assert cm.find(ReferenceCommand) is cm.terms["motion"]
    assert cm.find_name(ReferenceCommand) == "motion"
    assert cm.find_optional(ContactReference) is None
    with pytest.raises(ContactMimicError) as info:
        cm.find(ContactReference)
    msg = str(info.value)
    assert "\n" not in msg and "ContactReference" in msg and "motion (MotionCommand)" in msg


def test_a_contact_task_provides_the_contact_reference(contact_env) -> None:
    cm = contact_env.command_manager
    cmd = cm.find(ContactReference)
    assert isinstance(cmd, ContactMotionCommand)
    assert cm.find(ReferenceCommand) is cmd  # a contact reference is a reference
    assert cm.find_optional(MotionSetCommand) is None


def test_two_terms_that_provide_one_protocol_are_one_error(tracking_env) -> None:
    cm = tracking_env.command_manager
    cm.terms["copy"] = cm.terms["motion"]
    try:
        with pytest.raises(ContactMimicError, match=r"2 command terms .*\(motion, copy\)"):
            cm.find(ReferenceCommand)
    finally:
        del cm.terms["copy"]


def test_a_class_is_judged_by_its_methods_before_an_env_is_built() -> None:
    assert class_may_provide(MotionCommand, ReferenceCommand)
    assert not class_may_provide(MotionCommand, ContactReference)
    assert class_may_provide(ContactMotionCommand, ContactReference)
    assert not class_may_provide(ContactMotionCommand, MotionSetCommand)
    assert class_may_provide(MultiMotionCommand, MotionSetCommand)


def test_the_on_off_check_asks_for_a_contact_command_before_building() -> None:
    require_contact_task(get_task(CONTACT_TASK).env_cfg(), CONTACT_TASK)
    with pytest.raises(ContactMimicError, match="Track-Stand-Squat has no contact command"):
        require_contact_task(get_task("Track-Stand-Squat").env_cfg(), "Track-Stand-Squat")


def test_the_key_joint_comes_from_the_task() -> None:
    sit = get_task(CONTACT_TASK)
    assert sit.clip_key_joint({"target_bodies": ["torso_link"]}) == "left_hip_pitch_joint"
    # a motion of a set, and a task that names none (Contact-Clip): by the target bodies
    chairs = get_task("Chair-Motions")
    assert chairs.clip_key_joint({"target_bodies": ["torso_link"]}, "Lean-Backrest-I") == (
        "waist_pitch_joint")
    clip = get_task("Contact-Clip")
    assert clip.clip_key_joint({"target_bodies": ["left_wrist_yaw_link"]}) == (
        "left_shoulder_pitch_joint")
    with pytest.raises(ContactMimicError, match="names no key joint") as info:
        get_task("Track-Stand-Squat").clip_key_joint({})
    assert "\n" not in str(info.value)


def test_terms_declare_their_deploy_kind_and_failure_fields() -> None:
    assert observation_kind(observations.base_lin_vel) == "base_lin_vel_b"
    assert observation_kind(motion_obs.motion_keypoints_b) == "reference_keypoints_b"
    assert observation_kind(motion_obs.robot_body_pos_b) == (
        "python:contactmimic.tasks.tracking.mdp.observations.robot_body_pos_b")
    assert failure_fields(motion_terminations.bad_body_height,
                          {"threshold": 0.25, "body_names": ("a", "b")}) == {
        "body_height_m": 0.25, "body_height_bodies": ["a", "b"]}
    assert failure_fields(terminations.time_out, {}) == {}

    @deploy_failure(lambda p: {"tilt_rad": float(p["limit"])})
    def tilted(env: object, limit: float) -> None: ...

    assert failure_fields(tilted, {"limit": 1}) == {"tilt_rad": 1.0}
    with pytest.raises(ContactMimicError, match="not in the contract; use one of"):
        deploy_observation("my_kind")
