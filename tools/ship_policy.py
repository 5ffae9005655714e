"""Ship a trained run as ``policies/<Task>/``: what ``cm-play --policy`` and ``cm-eval
--policy`` load on a CPU with no training.

    python tools/ship_policy.py logs/sit_and_squat/<run> [--checkpoint model_N.pt]
        [--out policies/Sit-And-Squat] [--keep-resume]

Writes ``policy.pt`` (the actor with its observation normaliser, the iteration and the
training infos; no critic, no optimizer), ``policy.onnx`` (rsl-rl's export with the task's
metadata), ``run.json`` (task, commit, iterations, worlds, card, wall time) and
``curve.md`` (the curve's key numbers, ``tools/summarize_run.py``). With ``--keep-resume``
the run's ``resume.pt`` is copied too (replacing the previous one), so a later session
can continue training from it (``cm-train --resume policies/<Task>/resume.pt``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import torch


def latest_checkpoint(run: Path) -> Path:
    models = sorted(run.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    if not models:
        raise SystemExit(f"error: no model_N.pt in {run}")
    return models[-1]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a cm-train run folder")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the latest")
    p.add_argument("--out", type=Path, default=None, help="default: policies/<Task>")
    p.add_argument("--keep-resume", action="store_true",
                   help="also copy resume.pt, to continue training later")
    args = p.parse_args()
    run_json = args.run / "run.json"
    if not run_json.is_file():
        raise SystemExit(f"error: {run_json} missing; pass a cm-train run folder")
    run = json.loads(run_json.read_text())
    ckpt = args.checkpoint or latest_checkpoint(args.run)
    state = torch.load(ckpt, map_location="cpu", weights_only=False)
    out = args.out or Path("policies") / run["task"]
    out.mkdir(parents=True, exist_ok=True)
    policy = {"format": "contactmimic-policy-1", "actor_state_dict": state["actor_state_dict"],
              "iter": state["iter"], "infos": state.get("infos") or {}}
    torch.save(policy, out / "policy.pt")
    run = {**run, "iterations": int(state["iter"]) + 1, "checkpoint": ckpt.name}
    (out / "run.json").write_text(json.dumps(run, indent=2))
    for name in ("env_cfg.json", "agent_cfg.json"):
        if (args.run / name).is_file():
            shutil.copy(args.run / name, out / name)
    if args.keep_resume and (args.run / "resume.pt").is_file():
        shutil.copy(args.run / "resume.pt", out / "resume.pt")
    tools = Path(__file__).resolve().parent
    curve = subprocess.run([sys.executable, str(tools / "summarize_run.py"), str(args.run),
                            "--every", "100"], capture_output=True, text=True)
    if curve.returncode == 0:
        (out / "curve.md").write_text(curve.stdout)
    onnx = subprocess.run([sys.executable, "-m", "contactmimic.cli.play", "--policy", str(out),
                           "--device", "cpu", "--steps", "1", "--export-onnx",
                           str(out / "policy.onnx")], capture_output=True, text=True)
    if onnx.returncode != 0:
        print(onnx.stderr.strip().splitlines()[-1], file=sys.stderr)
        return 2
    print(f"shipped {run['task']} ({run['iterations']} iterations) to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
