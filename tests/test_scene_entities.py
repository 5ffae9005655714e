"""The scene as named entities, on Pick-Box-From-Table (a free box on a fixed table): the
entities and their (body, entity/part) contact columns, the clip's box track, removal of
both, a dropped box coming to rest on the table top, and one-line errors."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ClipFormatError, ContactMimicError
from contactmimic.objects.library import make_box, make_table
from contactmimic.objects.parts import qualified_part_names
from contactmimic.objects.serialize import scene_objects_from_metadata, scene_objects_metadata
from contactmimic.registry import get_task
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, compile_scene

TASK = "Pick-Box-From-Table"
LIFTED_FRAME = 250  # 5 s: the box is held 20 cm above the top


@pytest.fixture(scope="module")
def env() -> ManagerBasedRLEnv:
    cfg = get_task(TASK).env_cfg()
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    cfg.terminations = {}
    return ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")


def test_entities_and_their_contact_columns(env) -> None:
    assert list(env.scene) == ["table", "box"]
    assert env.scene["table"].fixed and not env.scene["box"].fixed
    assert [o.name for o in env.scene.free_objects] == ["box"]
    contacts = env.scene.contacts
    assert contacts.part_names == ("table/top", "table/legs", "box/surface")
    n, b = env.num_envs, len(env.cfg.robot.contact_bodies)
    assert contacts.force().shape == contacts.distance().shape == (n, b, 3)
    # the columns are the entities' own arrays side by side
    assert torch.equal(contacts.distance()[..., 2:], env.scene["box"].distance())
    cmd = env.command_manager.get_term("motion")
    assert cmd.object is env.scene["box"]  # the entity the clip moves
    assert cmd.part_names == contacts.part_names
    assert cmd.clip.metadata["target_parts"] == ["box/surface"]


def test_unknown_entity_is_one_line(env) -> None:
    with pytest.raises(ContactMimicError, match=r"no object 'chair' \(its objects: table, box\)"):
        env.scene["chair"]


def test_start_puts_the_box_on_its_track_and_removal_parks_both(env) -> None:
    cmd = env.command_manager.get_term("motion")
    env.reset()
    w0 = torch.tensor([True, False])
    cmd.start_episode(w0, LIFTED_FRAME)
    cmd.start_episode(~w0, LIFTED_FRAME, removed=True)
    env.refresh_after_state_write(torch.ones(2, dtype=torch.bool))
    box, table = env.scene["box"], env.scene["table"]
    track = torch.as_tensor(cmd.clip.object_pose[LIFTED_FRAME])
    assert torch.allclose(box.pos_w[0], track[:3], atol=1e-6)
    assert float(box.pos_w[0, 2]) > 0.55 + 0.10 + 0.15  # lifted off the top (0.55 m)
    assert torch.equal(table.pos_w[0], table.default_pose[:3])
    for entity in (box, table):  # removal parks both, out of reach
        assert torch.equal(entity.pos_w[1], entity.park_pose[:3])
    labels = cmd.target_labels
    assert labels[0, :, 2].sum() == 2  # both wrists on box/surface
    assert labels[1].sum() == 0


def test_a_dropped_box_comes_to_rest_on_the_table_which_stays(env) -> None:
    env.reset()
    box, table = env.scene["box"], env.scene["table"]
    everyone = torch.ones(2, dtype=torch.bool)
    # an episode with the objects in place (a reset may draw their removal)
    env.command_manager.get_term("motion").start_episode(everyone, 0, removed=False)
    start = box.default_pose.clone()
    start[2] += 0.10  # 10 cm above its place on the top
    box.write_pose(everyone, start)
    standing = env.default_joint_pos
    env.robot.write_joint_state(everyone, standing, torch.zeros_like(standing))
    env.refresh_after_state_write(everyone)
    env.robot.set_joint_targets(env.default_joint_pos)
    for _ in range(40):  # 0.8 s: a 10 cm fall takes 0.14 s
        env.sim.step()
    rest_z = 0.55 + 0.10  # the top's surface + the box's half height
    assert torch.allclose(box.pos_w[:, 2], torch.full((2,), rest_z), atol=3e-3)
    assert torch.allclose(box.pos_w[:, :2], start[:2].expand(2, 2), atol=5e-3)
    assert torch.equal(table.pos_w, table.default_pose[:3].expand(2, 3))


def test_scene_objects_are_keyed_by_name() -> None:
    box = make_box()
    with pytest.raises(ContactMimicError, match=r"SceneCfg.objects\['crate'\] is the object named "
                       r"'box'; key each object by its name"):
        compile_scene(SceneCfg(robot=robot_cfg(), objects={"crate": box}))


def test_clip_metadata_round_trips_the_scene() -> None:
    table, box = make_table(), make_box(pos=(0.0, 0.0, 0.9))
    meta = scene_objects_metadata((table, box), box)
    assert meta["object"]["name"] == "box"
    objects = scene_objects_from_metadata(meta)
    assert [o.name for o in objects] == ["table", "box"]
    assert qualified_part_names(objects) == ("table/top", "table/legs", "box/surface")
    assert qualified_part_names(objects[1:]) == ("surface",)  # one object: bare part names
    # a one-object clip keeps its format: no "objects" key
    assert "objects" not in scene_objects_metadata((box,), box)
    with pytest.raises(ContactMimicError, match="more than once"):
        scene_objects_from_metadata({"objects": [meta["object"], meta["object"]]})


def test_one_object_clip_on_a_two_object_scene_is_one_line(env, tmp_path) -> None:
    from contactmimic.motion.clip import save_clip
    from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand

    cmd = env.command_manager.get_term("motion")
    clip = dataclasses.replace(cmd.clip, object_part_names=("surface",),
                               contact_labels=cmd.clip.contact_labels[..., 2:])
    path = tmp_path / "box_only.npz"
    save_clip(clip, path)
    cfg = dataclasses.replace(env.cfg.commands["motion"], clip_path=str(path), far_clip_path=None)
    with pytest.raises(ClipFormatError, match=r"label object parts \['surface'\] do not match "
                       r"those of the scene's 'table', 'box'"):
        ContactMotionCommand(cfg, env)
