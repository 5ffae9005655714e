"""docs/extending.md, "A newcomer's three changes", done as the section writes them: each
of its blocks written to a file of its own (a term module, an object kind, a motion module
in the contact family's folder) and imported, the term's one config line applied, each env
built with 2 worlds on the CPU and stepped, and what it computes checked by hand."""

from __future__ import annotations

import importlib
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest
import torch
from doc_examples import (
    FILE_SECTIONS,
    hold_reference,
    section_blocks,
    start_worlds,
    task_contact_frame,
)

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task

REPO = Path(__file__).resolve().parents[1]
PAGE = "extending.md"
NUM_ENVS = 2


def page_files() -> dict[str, str]:
    """The section's blocks by what their first line names: a file (``# my_terms.py``) or,
    for the term's config line, ``"cfg"``."""
    files = {}
    for block in section_blocks(PAGE, FILE_SECTIONS[PAGE]):
        first = block.splitlines()[0]
        files[first.removeprefix("# ").strip() if first.startswith("# ") else "cfg"] = block
    return files


FILES = page_files()


def import_file(folder: Path, name: str, package: str | None = None) -> ModuleType:
    """Write the page's block ``name`` as ``folder/<its file name>`` and import it (as a
    module of ``package`` when given)."""
    path = folder / Path(name).name
    path.write_text(FILES[name])
    module = f"{package}.{path.stem}" if package else path.stem
    return importlib.import_module(module)


def test_the_section_has_the_three_files_and_the_line() -> None:
    assert set(FILES) == {"my_terms.py", "cfg", "my_objects.py", "tasks/contact/my_motion.py"}
    lines = [ln for ln in FILES["cfg"].splitlines() if ln.strip()]
    assert len(lines) == 2 and lines[0].startswith("from my_terms import")  # import + line


def test_a_contact_reward_term_is_one_file_and_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from contactmimic.managers.term_cfg import RewardTermCfg

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_terms", raising=False)
    import_file(tmp_path, "my_terms.py")
    task = "Sit-And-Squat"
    cfg = get_task(task).env_cfg()  # what the task's env_cfg gives, then the line
    line = compile(FILES["cfg"], f"docs/{PAGE}", "exec")
    exec(line, {"cfg": cfg, "RewardTermCfg": RewardTermCfg})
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


@pytest.fixture
def restore_object_kinds() -> Iterator[None]:
    from contactmimic.objects import OBJECT_MAKERS

    saved = dict(OBJECT_MAKERS)
    yield
    OBJECT_MAKERS.clear()
    OBJECT_MAKERS.update(saved)


def test_an_object_kind_with_parts_is_one_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, restore_object_kinds: None
) -> None:
    from contactmimic.objects import object_maker
    from contactmimic.objects.serialize import object_from_dict, object_to_dict

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_objects", raising=False)
    module = import_file(tmp_path, "my_objects.py")
    assert object_maker("bench") is module.make_bench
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

    (family_folder / "my_motion.py").write_text(FILES["tasks/contact/my_motion.py"])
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
