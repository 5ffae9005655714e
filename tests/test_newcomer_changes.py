"""docs/extending.md, "A newcomer's three changes", done as the section writes them: the
term module, its config line and the object kind are files of the page's package, installed
with pip and imported from there (``doc_package.py``), the motion module is written into the
contact family's folder; each env built with 2 worlds on the CPU and stepped, and what it
computes checked by hand."""

from __future__ import annotations

import importlib
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch
from doc_examples import hold_reference, start_worlds, task_contact_frame
from doc_package import doc_package, module_of, page_files

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task

REPO = Path(__file__).resolve().parents[1]
NUM_ENVS = 2
SECTION = ("my_package/terms.py", "my_package/sit_contacts.py", "my_package/objects.py",
           "tasks/contact/my_motion.py")
"""The section's blocks, in page order: the term, the function with its config line, the
object kind, the motion module."""


def test_the_section_has_the_three_files_and_the_line() -> None:
    files = page_files()
    assert [name for name in files if name in SECTION] == list(SECTION)
    lines = [ln.strip() for ln in files["my_package/sit_contacts.py"].splitlines()]
    assert [ln for ln in lines if ln.startswith("cfg.rewards[")] == [
        'cfg.rewards["contacts_made"] = RewardTermCfg(contacts_made, {"command_name": "motion"},']
    assert "from my_package.terms import contacts_made" in lines  # the package's own module
    assert "from contactmimic.managers.term_cfg import RewardTermCfg" in lines


def test_a_contact_reward_term_is_one_file_and_one_line() -> None:
    doc_package()
    task = "Sit-And-Squat"
    cfg = module_of("my_package/sit_contacts.py").sit_and_squat_with_contacts_made()
    term = cfg.rewards["contacts_made"]
    assert term.func is module_of("my_package/terms.py").contacts_made and term.weight == 0.5
    env = get_task(task).make_env(cfg, num_envs=3, device="cpu")
    i = env.reward_manager.names.index("contacts_made")
    cmd = env.command_manager.get_term("motion")
    # world 0 seated on the chair, its pelvis contact commanded; worlds 1 and 2 standing,
    # world 1 commanded to sit on the seat (a contact it does not make), world 2 nothing
    start_worlds(env, task, [(task_contact_frame(cmd), False), (0, False), (0, False)])
    pelvis = cmd.body_names.index("pelvis")
    cmd.override[1, pelvis] = 1.0
    cmd.override[2, pelvis] = 0.0
    for _ in range(4):
        target = cmd.target_labels.clone() > 0.5  # what this step scores
        env.step(hold_reference(env))
        value = env.reward_manager.step_values[i] / (0.5 * env.step_dt)
        force = env.scene.contacts.force()
        by_hand = []
        for w in range(env.num_envs):
            pairs = [(b, p) for b in range(target.shape[1]) for p in range(target.shape[2])
                     if target[w, b, p]]
            made = sum(float(force[w, b, p]) > 1.0 for b, p in pairs)
            by_hand.append(made / len(pairs) if pairs else 1.0)
        assert torch.allclose(value, torch.tensor(by_hand), atol=1e-6), (value, by_hand)
        assert [bool(t.any()) for t in target] == [True, True, False]
    assert by_hand == [1.0, 0.0, 1.0]  # made; missing; nothing commanded counts as 1
    env.close()


def test_an_object_kind_with_parts_is_one_file() -> None:
    """The kind stays registered, as an installed package's does for the session."""
    from contactmimic.objects import object_maker
    from contactmimic.objects.serialize import object_from_dict, object_to_dict

    doc_package()  # its entry points registered the kind
    assert object_maker("bench") is module_of("my_package/objects.py").make_bench
    bench = object_maker("bench")(pos=(0.6, 0.0, 0.0))
    assert object_from_dict(object_to_dict(bench)) == bench  # what a clip carries of it
    cfg = get_task("Track-Stand-Squat").env_cfg()
    cfg.scene.objects["bench"] = bench  # the scene's entry
    env = ManagerBasedRLEnv(cfg, num_envs=NUM_ENVS, device="cpu")
    entity = env.scene["bench"]
    assert entity.fixed and entity.part_names == ("seat", "legs")
    assert env.scene.contacts.part_names == ("seat", "legs")
    assert torch.allclose(entity.pos_w, torch.tensor([0.6, 0.0, 0.0]).expand(NUM_ENVS, 3))
    # d(pelvis, seat) by hand: the pelvis origin is above the seat's top face (z 0.42) and
    # behind its back edge (x 0.6 - 0.175), so the distance is to that edge
    env.step(torch.zeros(NUM_ENVS, env.num_actions))
    pelvis = env.sim.xpos[:, env.robot.body_ids(["pelvis"])[0]]
    gap_x, gap_z = 0.6 - 0.175 - pelvis[:, 0], pelvis[:, 2] - 0.42
    assert (gap_x > 0).all() and (gap_z > 0).all() and (pelvis[:, 1].abs() < 0.5).all()
    row = entity.contact_bodies.index("pelvis")
    expected = torch.sqrt(gap_x**2 + gap_z**2)
    assert torch.allclose(entity.distance()[:, row, 0], expected, atol=1e-5)
    assert (entity.force() == 0).all()  # nothing touches it, standing half a metre away
    env.close()


@pytest.fixture
def family_folder(tmp_path: Path) -> Iterator[Path]:
    """A folder the registry reads as part of the contact family's (``tasks/contact/``):
    a module written there is one of the family's task modules. Whatever it registers is
    unregistered afterwards."""
    import contactmimic.tasks.contact as family
    from contactmimic import registry
    from contactmimic.registry import list_tasks
    from contactmimic.tasks.contact import settings

    list_tasks()  # the shipped tasks, imported first
    tasks, motions = dict(registry._TASKS), dict(settings.MOTIONS)
    folder = tmp_path / "contact"
    folder.mkdir()
    family.__path__.append(str(folder))
    yield folder
    family.__path__.remove(str(folder))
    for name in [m for m in sys.modules if m.startswith("contactmimic.tasks.contact.my_")]:
        del sys.modules[name]
    registry._TASKS.clear()
    registry._TASKS.update(tasks)
    settings.MOTIONS.clear()
    settings.MOTIONS.update(motions)


def test_a_motion_task_is_one_module_in_its_family_folder(
    family_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The clip is Lean-Against-Table's, copied as ``data/humoto_clips/my_motion*.npz``
    of the working directory (clips resolve from there first)."""
    import contactmimic.tasks as tasks_pkg
    from contactmimic.registry import task_modules
    from contactmimic.tasks.contact.settings import registered_motions

    clips = tmp_path / "data" / "humoto_clips"
    clips.mkdir(parents=True)
    for src in (REPO / "data" / "humoto_clips").glob("lean_against_table*.npz"):
        shutil.copy(src, clips / src.name.replace("lean_against_table", "my_motion"))
    monkeypatch.chdir(tmp_path)

    (family_folder / "my_motion.py").write_text(page_files()["tasks/contact/my_motion.py"])
    found = [m for m in task_modules(tasks_pkg.__path__, tasks_pkg.__name__)
             if m.endswith(".my_motion")]
    assert found == ["contactmimic.tasks.contact.my_motion"]  # the registry lists it
    importlib.import_module(found[0])  # as the registry does when it loads the tasks
    for suffix in ("", "-Keypoint-Only", "-No-Aug"):
        assert get_task(f"My-Motion{suffix}").info["motion"] == "My-Motion"
    (mine,) = [m for m in registered_motions() if m.name == "My-Motion"]
    assert len(mine.far_clip or ()) == 3

    spec = get_task("My-Motion")
    env = spec.make_env(spec.env_cfg(), num_envs=NUM_ENVS, device="cpu")
    cmd = env.command_manager.get_term("motion")
    assert cmd.num_clips == 4  # the clip and its three far variants
    assert env.scene.contacts.part_names == cmd.part_names == ("top", "legs")
    assert spec.clip_key_joint(cmd.clip.metadata) == "waist_pitch_joint"
    everyone = torch.ones(NUM_ENVS, dtype=torch.bool)
    env.reset()
    cmd.start_episode(everyone, 0)  # on the reference's first frame, the table in place
    env.refresh_after_state_write(everyone)
    env.refresh_observations()
    for _ in range(3):
        _, reward, dones, _ = env.step(hold_reference(env))
        assert torch.isfinite(reward).all() and not bool(dones.any())
    assert (cmd.time_steps == 3).all()  # the reference advanced one frame a step
    assert torch.allclose(env.scene["table"].pos_w, cmd.ref_object_pose[0, :3].expand(2, 3))
    env.close()
