"""Task registry: lookup, listing and the error for an unknown task id."""

from __future__ import annotations

import subprocess
import sys

import pytest

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.errors import ContactMimicError, UnknownTaskError
from contactmimic.registry import TaskSpec, get_task, list_tasks, register_task, task_modules
from contactmimic.rl.runner_cfg import RunnerCfg


def test_unknown_task_names_the_list_command() -> None:
    with pytest.raises(UnknownTaskError) as info:
        get_task("Nope")
    msg = str(info.value)
    assert isinstance(info.value, ContactMimicError)
    assert "'Nope'" in msg and "cm-train --list" in msg
    assert "\n" not in msg


def test_unknown_task_suggests_close_names() -> None:
    with pytest.raises(UnknownTaskError, match="did you mean Track-Stand-Squat"):
        get_task("Track-Stand-Squad")


def test_list_tasks_includes_stand_squat() -> None:
    tasks = list_tasks()
    names = [t.name for t in tasks]
    assert "Track-Stand-Squat" in names
    assert names == sorted(names)
    assert all(isinstance(t, TaskSpec) and t.description for t in tasks)


def test_listing_imports_no_recipe_and_no_simulator() -> None:
    """The per-robot ``config`` packages (a family's HELPERS) are not walked into: listing
    the tasks imports no recipe, no torch and no MuJoCo."""
    code = ("import sys; from contactmimic.registry import list_tasks; n = len(list_tasks()); "
            "print(n, sorted(m for m in sys.modules if '.config' in m or m in "
            "('torch', 'mujoco', 'warp')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    count, loaded = proc.stdout.split(" ", 1)
    assert int(count) > 30 and loaded.strip() == "[]", proc.stdout


def test_task_builds_configs() -> None:
    spec = get_task("Track-Stand-Squat")
    env_cfg = spec.env_cfg()
    assert isinstance(env_cfg, EnvCfg)
    assert env_cfg.episode_length_s == 10.0
    assert {"actor", "critic"} <= set(env_cfg.observations)
    assert isinstance(spec.runner_cfg(), RunnerCfg)
    assert spec.env_cfg() is not env_cfg  # a fresh config per call: tasks can edit theirs


def test_registering_a_different_spec_twice_fails() -> None:
    spec = get_task("Track-Stand-Squat")
    assert register_task(spec) is spec  # the same spec again is fine
    clash = TaskSpec(name=spec.name, env_cfg=spec.env_cfg, runner_cfg=spec.runner_cfg)
    with pytest.raises(ValueError, match="registered twice"):
        register_task(clash)


def test_task_modules_skip_helpers_and_a_familys_subpackages(tmp_path, monkeypatch) -> None:
    """Listing tasks imports a family's task modules only: its HELPERS and its subpackages
    (``mdp/``, ``config/``: commands, terms, recipes) wait until a task is built."""
    root = tmp_path / "listed_tasks"
    family = root / "fam"
    (family / "mdp").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (family / "__init__.py").write_text('HELPERS = ("recipe",)\n')
    (family / "motion_a.py").write_text("")
    (family / "_private.py").write_text("")
    (family / "recipe.py").write_text("raise ImportError('a recipe is not a task module')\n")
    (family / "mdp" / "__init__.py").write_text("raise ImportError('mdp/ is not listed')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import listed_tasks

    assert list(task_modules(listed_tasks.__path__, "listed_tasks")) == [
        "listed_tasks.fam.motion_a"]


def test_the_shipped_families_list_no_mdp_module() -> None:
    import contactmimic.tasks as pkg

    names = list(task_modules(pkg.__path__, pkg.__name__))
    assert "contactmimic.tasks.contact.sit_and_squat" in names
    assert "contactmimic.tasks.tracking.track_stand_squat" in names
    assert not [n for n in names if ".mdp" in n or n.endswith(("recipe", "clip_command"))]
