"""Where the commands that read a shipped policy folder (``policies/<Task>``, written by
``tools/ship_policy.py``) write their own files, and the motions such a policy plays. Imports
nothing heavy: both are answered before torch, warp and MuJoCo load.

A shipped folder's files (``policy.pt``, ``policy.onnx``, ``eval/``, ...) are part of the
checkout and never overwritten implicitly: ``cm-eval`` and ``cm-deploy-check`` write into
``logs/policies/<Task>/`` of the working directory (ignored by git, beside the training
runs) unless ``--out`` names a folder, which is the explicit way to replace them."""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

from contactmimic.errors import CheckpointError

LOCAL_ROOT = Path("logs") / "policies"
"""Where commands write what they make of a shipped policy folder, per folder name."""


def is_shipped(folder: Path) -> bool:
    """A folder written by ``tools/ship_policy.py``: ``policy.pt`` beside ``run.json``."""
    return (folder / "policy.pt").is_file() and (folder / "run.json").is_file()


def output_folder(source: Path, kind: str, out: str | Path | None) -> tuple[Path, str]:
    """Where a command writes its ``kind`` files (``eval``, ``deploy``) for the policy in
    folder ``source``, and a line saying so ('' when nothing needs saying): ``out`` when
    given; for a shipped folder ``logs/policies/<name>/<kind>``, its own ``<kind>`` left as
    it is; else ``source/<kind>`` (a run folder of the user's)."""
    if out is not None:
        return Path(out), ""
    if not is_shipped(source):
        return source / kind, ""
    folder, own = LOCAL_ROOT / source.resolve().name / kind, source / kind
    if own.exists():
        return folder, f"(the shipped {own} is left as it is; --out {own} replaces it)"
    return folder, (f"(outside the shipped folder {source}, which is left as it is; --out "
                    f"{own} writes into it)")


def policy_motions(run: dict[str, Any]) -> tuple[str, ...] | None:
    """The motions of the policy whose ``run.json`` is ``run``, read from its task's
    ``TaskSpec.motions`` and recorded options; None for a policy of one motion."""
    from contactmimic.registry import get_task

    spec = get_task(str(run["task"]))
    if spec.motions is None:
        return None
    return tuple(spec.motions(**dict(run.get("task_options") or {})))


def motions_help() -> str:
    """The motions ``cm-play --motion`` takes, per registered task of several motions."""
    from contactmimic.registry import list_tasks

    sets = [f"{t.name}: {', '.join(t.motions())}" if not t.options
            else f"{t.name}: the motions of its run's --{t.options[0].replace('_', '-')}"
            for t in list_tasks() if t.motions is not None]
    return "; ".join(sets) if sets else "no registered task has several motions"


def check_motion(run: dict[str, Any], motion: str) -> None:
    """One error line for a ``--motion`` the policy of ``run`` does not have (or any
    ``--motion`` for a policy of one motion)."""
    names = policy_motions(run)
    if names is None:
        raise CheckpointError(f"--motion is for a policy of several motions; {run['task']} "
                              "follows one clip (play it without --motion)")
    if motion not in names:
        close = difflib.get_close_matches(motion, names, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise CheckpointError(f"unknown motion '{motion}'{hint}; {run['task']} plays "
                              f"{', '.join(names)}: pass one of them to --motion")
