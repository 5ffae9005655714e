"""The code blocks of the docs pages that extend the library, run as they stand
(docs/contact_terms.md, docs/objects.md; docs/extending.md's are the files of a package,
installed and imported by ``doc_package.py``), and one env per contact task with every
config of the pages applied, built once per test session (4 worlds, CPU).

The pages' examples read objects and contacts; they run in a one-object task (the chair of
Sit-And-Squat) and a two-object one (the fixed table and free box of Pick-Box-From-Table)."""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Any

import torch
from doc_package import doc_package

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.registry import get_task

REPO = Path(__file__).resolve().parents[1]
PAGES = {"contact_terms.md": "", "objects.md": "## In the env"}
"""The pages and the section of each whose blocks run (all of the page where empty: the
other sections of docs/objects.md show calls on arguments they do not build)."""
DOC_TASKS = ("Sit-And-Squat", "Pick-Box-From-Table")
NUM_ENVS = 4
HELD_CONTACTS = {
    "Sit-And-Squat": ("pelvis",),
    "Pick-Box-From-Table": ("left_wrist_yaw_link", "right_wrist_yaw_link"),
}
"""The bodies whose commanded contacts a robot held on its reference makes in each task:
the seated pelvis carries the robot's weight (its thighs rest 4 mm above the seat), both
wrists hold the box."""


def _section(text: str, heading: str) -> tuple[int, int]:
    """Where the section ``heading`` (a ``## `` line) of ``text`` starts and ends."""
    start = text.index(heading)
    end = text.find("\n## ", start + 1)
    return start, len(text) if end < 0 else end


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def code_blocks(page: str) -> list[str]:
    """The python blocks of ``page`` (of its section in ``PAGES``), in order."""
    text = (REPO / "docs" / page).read_text()
    if PAGES[page]:
        start, end = _section(text, PAGES[page])
        text = text[start:end]
    return _python_blocks(text)


def is_config(block: str) -> bool:
    """A block that edits a task config (``cfg.<...>`` at the start of a line)."""
    return re.search(r"^cfg\.", block, flags=re.M) is not None


def _run(block: str, page: str, ns: dict[str, Any]) -> None:
    exec(compile(block, f"docs/{page}", "exec"), ns)


@functools.cache
def page_namespace(page: str) -> dict[str, Any]:
    """Every block of ``page`` run once, in order (config blocks on a fresh Sit-And-Squat
    config, ``ns["cfg"]``): the page's functions and classes, its registrations done."""
    ns: dict[str, Any] = {}
    for block in code_blocks(page):
        if is_config(block):
            ns["cfg"] = get_task("Sit-And-Squat").env_cfg()
        _run(block, page, ns)
    return ns


def configure(cfg: EnvCfg) -> EnvCfg:
    """``cfg`` with every config block of every page applied, in page order."""
    for page in PAGES:
        ns = page_namespace(page)
        for block in filter(is_config, code_blocks(page)):
            ns["cfg"] = cfg
            _run(block, page, ns)
    return cfg


@functools.cache
def doc_env(task: str) -> ManagerBasedRLEnv:
    """``task`` with the pages' config blocks and docs/extending.md's terms
    (``add_my_terms`` of the installed ``my_package.tasks``), without pushes, built by that
    package's task (``My-Sit-And-Squat``: its env class, ``CountingEnv``). Shared by the
    tests of the session: each sets its worlds up itself."""
    package = doc_package()  # installs the page's package, registers its task
    cfg = package["add_my_terms"](configure(get_task(task).env_cfg()))
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    return get_task("My-Sit-And-Squat").make_env(cfg, num_envs=NUM_ENVS, device="cpu")


def task_contact_frame(cmd: Any) -> int:
    """The middle one of the clip frames in which every task pair is in contact."""
    on = (cmd.orig_labels[:, cmd.task_mask > 0.5] > 0.5).all(-1)
    frames = torch.nonzero(on)[:, 0]
    return int(frames[len(frames) // 2])


def start_worlds(env: ManagerBasedRLEnv, task: str, starts: list[tuple[int, bool]]) -> None:
    """World w on clip frame ``starts[w][0]``, its task labels flipped where
    ``starts[w][1]``; only the held contacts of the task commanded (``HELD_CONTACTS``)."""
    cmd = env.command_manager.get_term("motion")
    torch.manual_seed(0)  # the reset's draws (masses, frictions) do not depend on test order
    env.reset()
    for w, (frame, flip) in enumerate(starts):
        cmd.start_episode(torch.arange(env.num_envs) == w, frame, flip=flip)
    cmd.set_contact_override(0.0, [b for b in cmd.body_names if b not in HELD_CONTACTS[task]])
    env.refresh_after_state_write(torch.ones(env.num_envs, dtype=torch.bool))


def hold_reference(env: ManagerBasedRLEnv) -> torch.Tensor:
    """The action that puts the joint targets on the reference's joint positions."""
    (term,) = env.action_manager.terms.values()
    ref = env.command_manager.get_term("motion").joint_pos
    return (ref - term.offset) / term.scale
