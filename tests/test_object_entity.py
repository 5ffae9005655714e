"""The object as a scene entity on the real backend (CPU): masked pose writes read back and
move the simulated body, parking takes it out of reach, the clip's label axes are checked
against the entity at build, and the events' declared model fields are per world."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ClipFormatError
from contactmimic.motion.clip import load_clip, resolve_clip_path, save_clip
from contactmimic.registry import get_task
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand


def quiet_env(task: str) -> ManagerBasedRLEnv:
    cfg = get_task(task).env_cfg()
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}  # no pushes
    cfg.terminations = {}
    return ManagerBasedRLEnv(cfg, num_envs=3, device="cpu")


@pytest.fixture(scope="module", params=["Sit-And-Squat", "Pick-Up-Box"])
def env(request: pytest.FixtureRequest) -> ManagerBasedRLEnv:
    """A fixed object (the chair, a mocap body) and a free one (the box, a free joint)."""
    return quiet_env(request.param)


def test_pose_write_reads_back_moves_the_body_and_leaves_other_worlds(env) -> None:
    (obj,) = env.scene.objects.values()
    assert obj is env.scene[obj.name] and obj.fixed == env.cfg.scene.objects[obj.name].fixed
    env.reset()
    before = torch.cat(obj.pose_w, dim=-1).clone()
    half = math.pi / 4  # a quarter turn about z
    target = obj.default_pose.clone()
    target[:3] += torch.tensor([0.3, -0.2, 0.05])
    target[3:] = torch.tensor([math.cos(half), 0.0, 0.0, math.sin(half)])
    world1 = torch.tensor([False, True, False])
    if not obj.fixed:  # a moving free object: the write puts it at rest
        dof = int(env.mj_model.jnt_dofadr[env.mj_model.joint(f"{obj.name}/free").id])
        env.sim.qvel[:, dof : dof + 6] = 1.0
    obj.write_pose(world1, target)
    env.refresh_after_state_write(world1)

    pos, quat = obj.pose_w
    assert torch.allclose(pos[1], target[:3]) and torch.allclose(quat[1], target[3:])
    others = ~world1
    assert torch.equal(torch.cat((pos, quat), -1)[others], before[others])
    # the kinematics pass put the simulated body there, not only the state array
    assert torch.allclose(env.sim.xpos[1, obj.body_id], target[:3], atol=1e-5)
    assert torch.allclose(env.sim.xquat[1, obj.body_id], target[3:], atol=1e-5)
    if not obj.fixed:
        assert torch.all(env.sim.qvel[1, dof : dof + 6] == 0.0)
        assert torch.all(env.sim.qvel[0, dof : dof + 6] == 1.0)  # masked: world 0 moves on
        env.sim.qvel[:, dof : dof + 6] = 0.0


def test_parking_takes_the_object_out_of_reach_and_back(env) -> None:
    (obj,) = env.scene.objects.values()
    env.reset()
    everyone = torch.ones(env.num_envs, dtype=torch.bool)
    obj.write_pose(everyone, obj.default_pose)
    env.refresh_after_state_write(everyone)
    near = obj.distance().amin(dim=(1, 2))
    world0 = torch.tensor([True, False, False])
    obj.park(world0)
    env.refresh_after_state_write(world0)
    parked = env.sim.xpos[0, obj.body_id]
    assert torch.allclose(parked, obj.park_pose[:3], atol=1e-5)
    # 10 m under the floor (fixed) or 100 m away on the floor (free): every gap is large
    assert obj.distance()[0].min() > 5.0
    assert torch.allclose(obj.distance()[1:].amin(dim=(1, 2)), near[1:])
    # write_pose_or_park: back for world 0 where not parked, parked for world 2
    obj.write_pose_or_park(
        everyone, obj.default_pose.expand(3, 7).clone(), torch.tensor([False, False, True]))
    env.refresh_after_state_write(everyone)
    assert torch.allclose(obj.distance()[0].min(), near[0], atol=1e-5)
    assert obj.distance()[2].min() > 5.0


def test_declared_model_fields_are_per_world(env) -> None:
    """The contact recipe's events declare body_mass (link and object masses), geom and
    joint friction and the torso CoM: the simulator keeps exactly those per world, and the
    start-up randomisation gave each world its own values."""
    sim = env.sim
    assert set(sim.cfg.per_world_fields) == {
        "geom_friction", "body_ipos", "body_mass", "dof_frictionloss"}
    pelvis = int(env.robot.body_ids(["pelvis"])[0])
    mass = sim.model_field("body_mass")
    assert mass.shape[0] == env.num_envs
    assert mass[:, pelvis].unique().numel() == env.num_envs  # drawn per world
    assert sim.model_field("jnt_stiffness").shape[0] == 1  # nobody declares it: shared


def _clip_with(path: Path, axis: str) -> Path:
    """A copy of the chair clip whose labels have ``axis`` (bodies or parts) reversed."""
    clip = load_clip(resolve_clip_path(get_task("Sit-And-Squat").env_cfg()
                                       .commands["motion"].clip_path))
    if axis == "bodies":
        clip = dataclasses.replace(
            clip, contact_body_names=clip.contact_body_names[::-1],
            contact_labels=np.ascontiguousarray(clip.contact_labels[:, ::-1]))
    else:
        clip = dataclasses.replace(
            clip, object_part_names=clip.object_part_names[::-1],
            contact_labels=np.ascontiguousarray(clip.contact_labels[:, :, ::-1]))
    return save_clip(clip, path / f"chair_{axis}.npz")


@pytest.mark.parametrize("env", ["Sit-And-Squat"], indirect=True)
@pytest.mark.parametrize("axis, names", [("bodies", "contact bodies"), ("parts", "object parts")])
def test_clip_label_axes_must_match_the_entity(env, tmp_path: Path, axis: str, names: str
                                               ) -> None:
    cfg = dataclasses.replace(env.cfg.commands["motion"],
                              clip_path=str(_clip_with(tmp_path, axis)), far_clip_path=None)
    with pytest.raises(ClipFormatError) as err:
        ContactMotionCommand(cfg, env)
    message = str(err.value)
    assert f"label {names}" in message and "chair_" in message and "\n" not in message
    contacts = env.scene.contacts
    ours = contacts.contact_bodies if axis == "bodies" else contacts.part_names
    assert str(list(ours)) in message  # names the entity's axis it should have had
