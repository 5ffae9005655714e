"""Ship a trained run as ``policies/<Task>/``: what ``cm-play --policy`` and ``cm-eval
--policy`` load on a CPU with no training (``tools/ship_policy.py``).

The folder holds ``policy.pt`` (the actor with its observation normaliser, the iteration
and the training infos; no critic, no optimizer), ``policy.onnx`` (rsl-rl's export with the
task's metadata, ``rl/export.py``), ``run.json`` (the run's, plus iterations, the
checkpoint's name and every training piece, ``rl/run_pieces.py``), the run's
``env_cfg.json`` / ``agent_cfg.json``, ``curve.md`` (the curve's key numbers and the
pieces), for a task trained on a clip of the user's (``Contact-Clip
--clip``) that clip and its far variants in ``clip/``, and, when asked, the run's
``resume.pt`` (to continue training later: ``cm-train --resume policies/<Task>/resume.pt``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch

from contactmimic.errors import CheckpointError, ContactMimicError
from contactmimic.rl.policy_loader import (
    POLICY_FILE,
    RUN_FILE,
    PlaySettings,
    latest_checkpoint,
    load_policy,
    read_run,
)
from contactmimic.rl.run_pieces import (
    earlier_pieces,
    join_earlier,
    pieces_section,
    resolve_commits,
)
from contactmimic.rl.runner import RESUME_FILE, read_checkpoint
from contactmimic.utils.text import plural

POLICY_FORMAT = "contactmimic-policy-1"


def ship_run(run_dir: Path, checkpoint: Path | None = None, out: Path | None = None,
             keep_resume: bool = False, earlier_pieces_of: Path | None = None
             ) -> tuple[Path, dict]:
    """Write the shipped folder of ``run_dir`` (default checkpoint: the latest
    ``model_N.pt``; default folder: ``policies/<Task>``); returns it and its run record.
    ``earlier_pieces_of``: a ``run.json`` whose pieces come before the run's first (one
    that resumed a state whose record was lost, ``run_pieces.join_earlier``)."""
    ckpt = checkpoint or latest_checkpoint(run_dir)
    if ckpt is None or ckpt.name == POLICY_FILE:
        raise CheckpointError(f"no model_N.pt in {run_dir}; pass a cm-train run folder")
    run = read_run(ckpt)
    state = read_checkpoint(ckpt)
    out = out or Path("policies") / run["task"]
    out.mkdir(parents=True, exist_ok=True)
    policy = {"format": POLICY_FORMAT, "actor_state_dict": state["actor_state_dict"],
              "iter": state["iter"], "infos": state.get("infos") or {}}
    torch.save(policy, out / POLICY_FILE)
    run = {**run, "iterations": int(state["iter"]) + 1, "checkpoint": ckpt.name}
    pieces = earlier_pieces(run)
    if earlier_pieces_of is not None:
        pieces = join_earlier(pieces, json.loads(Path(earlier_pieces_of).read_text()))
    run["pieces"] = resolve_commits(pieces)  # every piece, commits found
    run["commit"] = run["pieces"][-1].get("commit", run.get("commit"))
    if (run.get("task_options") or {}).get("clip"):
        run["task_options"] = {**run["task_options"],
                               "clip": ship_clip(Path(run["task_options"]["clip"]), out)}
    (out / RUN_FILE).write_text(json.dumps(run, indent=2))
    for name in ("env_cfg.json", "agent_cfg.json"):
        if (run_dir / name).is_file():
            shutil.copy(run_dir / name, out / name)
    if keep_resume and (run_dir / RESUME_FILE).is_file():
        shutil.copy(run_dir / RESUME_FILE, out / RESUME_FILE)
    write_curve(run_dir, out / "curve.md", run)
    export_shipped_onnx(out)
    return out, run


def ship_clip(clip: Path, out: Path) -> str:
    """Copy a task option's clip and its far variants into ``out/clip/`` (a Contact-Clip
    run trains a clip of the user's, which another machine does not have); returns the
    clip's path relative to ``out``, which ``read_run`` resolves against the folder."""
    from contactmimic.motion.clip import load_clip_metadata
    from contactmimic.motion.far_variants import far_variant_paths

    if not clip.is_file():
        raise CheckpointError(f"the run's clip {clip} is missing; restore it (or re-import "
                              "it with tools/import_humoto.py) and ship again")
    fars = far_variant_paths(clip, load_clip_metadata(clip))
    folder = out / "clip"
    folder.mkdir(exist_ok=True)
    for path in (clip, *fars):
        shutil.copy(path, folder / path.name)
    return f"clip/{clip.name}"


def write_curve(run_dir: Path, path: Path, run: dict) -> None:
    """The run's curve every 100 iterations up to the shipped checkpoint, under a line
    saying what was shipped (iterations, worlds, device, how the run ended); a run without
    events gets none."""
    from contactmimic.eval.training_curve import run_curve, run_on_off_section

    iterations = int(run["iterations"])
    try:
        table, _ = run_curve(run_dir, every=100, last=iterations - 1)
    except ContactMimicError:
        return
    ended = f", stopped by {run['interrupted']}" if run.get("interrupted") else ""
    of_max = f" of the {run['max_iterations']} asked for" if run.get("max_iterations") else ""
    head = (f"# {run['task']}: training curve\n\n`{run['checkpoint']}`: "
            f"{plural(iterations, 'PPO iteration')}{of_max} ({run.get('num_envs', '?')} envs on "
            f"{run.get('device', '?')}{ended}); the rows stop at the shipped iteration.\n\n")
    path.write_text(head + table + pieces_section(run.get("pieces") or [])
                    + run_on_off_section(run_dir, last=iterations - 1))


def export_shipped_onnx(out: Path) -> Path:
    """``policy.onnx`` of the shipped ``policy.pt``, loaded as cm-play loads it (CPU)."""
    from contactmimic.rl.export import export_onnx
    from contactmimic.utils.runtime import default_warp_cache, init_warp

    default_warp_cache()
    init_warp("cpu")
    loaded = load_policy(out / POLICY_FILE, "cpu", PlaySettings(num_envs=1))
    return export_onnx(loaded.actor, loaded.env, loaded.spec.name, out / "policy.onnx")
