"""docs/extending.md as it stands: its blocks are the files of a package, installed with pip
into a folder of its own (``doc_package.py``) and run from there, inside the contact tasks
Sit-And-Squat (one object) and Pick-Box-From-Table (two), what they compute checked against
hand computations; its task and object kinds are found through the entry-point groups, in
this interpreter and in a fresh one as a user runs them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from doc_examples import (
    DOC_TASKS,
    doc_env,
    hold_reference,
    start_worlds,
    task_contact_frame,
)
from doc_package import doc_package, installed_site, page_files
from policy_helpers import fake_distribution

from contactmimic.registry import get_task

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def doc_namespace() -> dict:
    """The public names of the page's installed package (installed once per session)."""
    return doc_package()


def test_every_block_is_a_whole_file_with_its_imports(tmp_path: Path) -> None:
    """Each block names its file, and no name of a file is left undefined (ruff's F821
    over the package as the page writes it)."""
    files = page_files()
    assert "pyproject.toml" in files and "my_package/tasks.py" in files
    for name, text in files.items():
        if name.endswith(".py"):
            (tmp_path / name.replace("/", "__")).write_text(text)
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--isolated", "--select",
                           "F821,F401,F811", str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_installed_package_is_found_by_a_fresh_interpreter() -> None:
    """What a user who installed the page's package gets: ``cm-train --list`` shows its
    task, ``object_maker`` finds its kinds, and its task builds and steps (2 worlds)."""
    script = (
        "import runpy, sys\n"
        "sys.argv = ['cm-train', '--list']\n"
        "try:\n    runpy.run_module('contactmimic.cli.train', run_name='__main__')\n"
        "except SystemExit as e:\n    assert not e.code, e.code\n"
        "import torch\n"
        "from contactmimic.objects import object_maker\n"
        "from contactmimic.registry import get_task\n"
        "print('BENCH', object_maker('bench').__module__)\n"
        "spec = get_task('My-Sit-And-Squat')\n"
        "env = spec.make_env(spec.env_cfg(), num_envs=2, device='cpu')\n"
        "env.step(torch.zeros(2, env.num_actions))\n"
        "print('ENV', type(env).__module__, type(env.reward_manager).__module__,\n"
        "      'contact_hold_time' in env.reward_manager.names)\n")
    env = dict(os.environ, PYTHONPATH=str(installed_site()))
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "My-Sit-And-Squat" in proc.stdout and "a hold-time reward" in proc.stdout
    assert "BENCH my_package.objects" in proc.stdout
    assert "ENV my_package.envs my_package.managers True" in proc.stdout


def test_page_blocks_configure_a_contact_task(doc_namespace: dict) -> None:
    from contactmimic.managers.reward_manager import RewardManager

    spec = get_task("My-Sit-And-Squat")
    assert spec.env_class is doc_namespace["CountingEnv"]
    assert spec.clip_key_joint({}) == "left_hip_pitch_joint"  # cm-eval's, from its info
    cfg = spec.env_cfg()
    assert cfg.managers.rewards is doc_namespace["ContactPhaseRewardManager"]
    assert issubclass(cfg.managers.rewards, RewardManager)
    assert "contact_hold_time" in cfg.rewards and "joint_damping" in cfg.events
    motion = cfg.commands["motion"]
    assert motion.p_remove == 0.5 and motion.p_flip == 0.3  # the replaced settings


@pytest.mark.parametrize("task", DOC_TASKS)
def test_custom_manager_term_and_env_run_with_hand_checked_values(
    doc_namespace: dict, task: str,
) -> None:
    env = doc_env(task)
    assert isinstance(env, doc_namespace["CountingEnv"])
    rm = env.reward_manager
    assert isinstance(rm, doc_namespace["ContactPhaseRewardManager"])
    cmd = env.command_manager.get_term("motion")
    n = env.num_envs
    # the page's event declared dof_damping: one copy per world, each drawn in its range
    damping = env.sim.model_field("dof_damping")[:, env.robot.joint_dof_idx]
    assert damping.shape == (n, len(env.robot.joint_names))
    assert damping.min() >= 0.0 and damping.max() <= 0.1 and damping[:, 0].unique().numel() == n
    # worlds 0-1 on the task's contact (label on), world 2 there with the label flipped
    # off, world 3 standing; only the contacts a robot held on its reference makes are
    # commanded (the seated pelvis, the wrists on the box)
    frame = task_contact_frame(cmd)
    start_worlds(env, task, [(frame, False), (frame, False), (frame, True), (0, False)])
    ended_before = float(env.ended_episodes)
    names = rm.names
    hold_i = names.index("contact_hold_time")
    contact_rows = [names.index("contact_label_match"), names.index("contact_distance")]
    held = torch.zeros(n)
    most = torch.zeros(n)
    ended = 0
    for _ in range(8):
        target = cmd.target_labels.clone() > 0.5  # what this step scores
        _, reward, dones, _ = env.step(hold_reference(env))
        # the manager: the plain sum plus once more the contact terms where commanded
        commanded = target.flatten(1).any(-1)
        plain = rm.step_values.sum(0)
        extra = rm.step_values[contact_rows].sum(0)
        expected = plain + torch.where(commanded, extra, torch.zeros(n))
        assert torch.allclose(reward, expected, atol=1e-6)
        # the stateful term, counted by hand (it was reset where the episode ended)
        made = env.scene.contacts.force() > 1.0
        for w in range(n):
            ok = bool(target[w].any()) and bool((made[w] | ~target[w]).all())
            held[w] = held[w] + env.step_dt if ok else 0.0
        value = rm.step_values[hold_i] / (0.1 * env.step_dt)
        assert torch.allclose(value, held, atol=1e-5)
        most = torch.maximum(most, held)
        held = torch.where(dones, torch.zeros(n), held)
        ended += int(dones.sum())
    assert float(env.ended_episodes) - ended_before == ended
    assert (most[:2] > 0).all()  # the commanded worlds made their contacts
    assert (most[2:] == 0).all()  # nothing commanded: no hold time


def test_an_object_kind_from_outside_is_a_second_entity_with_hand_checked_distance(
    doc_namespace: dict,
) -> None:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.objects import object_maker

    assert object_maker("ottoman") is doc_namespace["make_ottoman"]
    cfg = doc_namespace["stand_squat_beside_an_ottoman"]()
    env = ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    ottoman = env.scene["ottoman"]
    assert ottoman.fixed and ottoman.part_names == ("seat",)
    assert torch.allclose(ottoman.pos_w, torch.tensor([0.5, 0.4, 0.0]).expand(2, 3))
    contacts = env.scene.contacts
    assert contacts.part_names == ("seat",)
    # d(pelvis, seat) by hand: the pelvis origin is above and beside the cylinder (r 0.17,
    # top 0.45 m), so its distance is to the top rim: radial and vertical gaps combined
    pelvis = contacts.contact_bodies.index("pelvis")
    p = env.sim.xpos[:, env.robot.body_ids(["pelvis"])[0]]
    radial = torch.linalg.norm(p[:, :2] - torch.tensor([0.5, 0.4]), dim=-1) - 0.17
    above = p[:, 2] - 0.45
    assert (radial > 0).all() and (above > 0).all()
    expected = torch.sqrt(radial**2 + above**2)
    assert torch.allclose(contacts.distance()[:, pelvis, 0], expected, atol=1e-5)
    assert torch.equal(ottoman.distance(), contacts.distance())  # the one entity's columns
    env.close()


def test_task_from_an_installed_package_is_listed(tmp_path: Path) -> None:
    """A distribution on the path declaring the entry-point group: cm-train --list shows
    its task (and a second one registered by a function entry)."""
    (tmp_path / "my_cm_tasks.py").write_text(
        "from contactmimic.tasks.tracking.config.g1.env_cfg import make_tracking_env_cfg\n"
        "from contactmimic.registry import TaskSpec, register_task\n"
        "from contactmimic.rl.runner_cfg import RunnerCfg\n"
        "register_task(TaskSpec('Track-From-Package', lambda: make_tracking_env_cfg("
        "'data/humoto_clips/stand_squat.npz'), lambda: RunnerCfg(experiment_name='pkg'),"
        " 'a task from an installed package'))\n"
        "def more():\n"
        "    register_task(TaskSpec('Track-From-Function', lambda: None, lambda: None, 'x'))\n")
    fake_distribution(tmp_path, "my-cm-tasks",
                      "[contactmimic.tasks]\nmine = my_cm_tasks\nmore = my_cm_tasks:more\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    proc = subprocess.run([sys.executable, "-m", "contactmimic.cli.train", "--list"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Track-From-Package" in proc.stdout and "a task from an installed package" in proc.stdout
    assert "Track-From-Function" in proc.stdout
    assert "Sit-And-Squat" in proc.stdout  # the shipped tasks are still there


def test_a_plugin_that_fails_to_import_is_one_error_line(tmp_path: Path) -> None:
    """An installed package whose task module does not import: cm-train --list says which
    package and entry point, in one line, instead of a traceback."""
    (tmp_path / "broken_cm_tasks.py").write_text("import no_such_module_here\n")
    fake_distribution(tmp_path, "broken-cm-tasks",
                      "[contactmimic.tasks]\nbroken = broken_cm_tasks\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    proc = subprocess.run([sys.executable, "-m", "contactmimic.cli.train", "--list"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "entry point 'broken = broken_cm_tasks' (contactmimic.tasks)" in lines[0]
    assert "package broken-cm-tasks" in lines[0] and "no_such_module_here" in lines[0]


def test_a_term_of_the_wrong_shape_is_one_error_at_build() -> None:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.errors import ContactMimicError
    from contactmimic.managers.term_cfg import RewardTermCfg

    def per_joint(env) -> torch.Tensor:  # (N, 29): forgot to sum over joints
        return env.robot.joint_pos.abs()

    cfg = get_task("Track-Stand-Squat").env_cfg()
    cfg.rewards["per_joint"] = RewardTermCfg(per_joint, weight=-0.1)
    with pytest.raises(ContactMimicError) as err:
        ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    message = str(err.value)
    assert "reward term 'per_joint'" in message and "(2, 29)" in message
    assert "(2,)" in message and "\n" not in message


def test_an_event_writing_an_undeclared_model_field_is_one_error_at_build() -> None:
    """Undeclared, the field would keep one copy for all worlds (world 0's value)."""
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.errors import UndeclaredModelFieldError
    from contactmimic.managers.term_cfg import EventTermCfg

    def heavier_links(env, env_mask: torch.Tensor) -> None:  # no @model_fields("body_mass")
        mass = env.sim.model_field("body_mass")
        mass.mul_(1.1)

    cfg = get_task("Track-Stand-Squat").env_cfg()
    cfg.events["heavier_links"] = EventTermCfg(heavier_links, mode="startup")
    with pytest.raises(UndeclaredModelFieldError) as err:
        ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    message = str(err.value)
    assert "event 'heavier_links'" in message and "'body_mass'" in message
    assert "@model_fields" in message and "\n" not in message


def test_declared_model_fields_are_collected_and_checked(tracking_env) -> None:
    from contactmimic.errors import ContactMimicError
    from contactmimic.managers.event_manager import (
        declared_model_fields,
        event_model_fields,
        model_fields,
    )
    from contactmimic.managers.term_cfg import EventTermCfg

    @model_fields("body_mass", "geom_friction")
    def declared(env, env_mask: torch.Tensor) -> None:
        pass

    terms = {
        "a": EventTermCfg(declared, mode="startup"),
        "b": EventTermCfg(declared, mode="reset", model_fields=("body_ipos",)),  # cfg wins
    }
    assert declared_model_fields(terms["a"]) == ("body_mass", "geom_friction")
    assert declared_model_fields(terms["b"]) == ("body_ipos",)
    mjm = tracking_env.mj_model
    assert event_model_fields(terms, mjm) == ("body_mass", "geom_friction", "body_ipos")
    with pytest.raises(ContactMimicError, match=r"'body_weight'.*MuJoCo model does not have"):
        event_model_fields({"c": EventTermCfg(declared, model_fields=("body_weight",))}, mjm)
    # the tracking recipe declares friction and CoM: exactly those are per world
    assert tracking_env.sim.cfg.per_world_fields == ("geom_friction", "body_ipos")
    assert tracking_env.sim.model_field("body_ipos").shape[0] == tracking_env.num_envs
    assert tracking_env.sim.model_field("body_mass").shape[0] == 1
