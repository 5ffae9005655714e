"""One-line answers come at once: ``--help``, ``--list`` and every argument error are given
before torch, warp and MuJoCo are imported (each case in its own interpreter, as a user
runs it), and say what to do."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "warp", "mujoco", "mujoco_warp")

_PROBE = (
    "import runpy, sys\n"
    "module, sys.argv = sys.argv[1], [sys.argv[1]] + sys.argv[2:]\n"
    "try:\n    runpy.run_module(module, run_name='__main__')\n"
    "except SystemExit as e:\n    code = e.code\n"
    f"print('LOADED', sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    "raise SystemExit(code)\n")


def answer(module: str, *args: str) -> subprocess.CompletedProcess[str]:
    """``module`` run with ``args``; its last stdout line lists the heavy modules loaded."""
    return subprocess.run([sys.executable, "-c", _PROBE, f"contactmimic.cli.{module}", *args],
                          capture_output=True, text=True, cwd=REPO, timeout=120)


def loaded(proc: subprocess.CompletedProcess[str]) -> str:
    return proc.stdout.strip().splitlines()[-1]


def error_line(proc: subprocess.CompletedProcess[str]) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    return lines[0]


def test_help_and_list_import_no_simulator() -> None:
    for module in ("train", "play", "eval", "deploy_check", "deploy", "deploy_sim"):
        proc = answer(module, "--help")
        assert proc.returncode == 0 and loaded(proc) == "LOADED []", (module, proc.stdout[-500:])
    proc = answer("train", "--list")
    assert proc.returncode == 0, proc.stderr
    assert "Track-Stand-Squat" in proc.stdout and "Sit-And-Squat-No-Aug" in proc.stdout
    assert "Contact-Clip" in proc.stdout
    assert loaded(proc) == "LOADED []"


@pytest.mark.parametrize(("module", "args", "message"), [
    ("train", ("--task", "Nope"), "unknown task 'Nope'"),
    ("train", ("--num-env", "4"), "unrecognized arguments: --num-env"),
    ("train", ("--device", "gpu"), "unknown device 'gpu'"),
    ("train", ("--resume", "nowhere/model_3.pt"), "no such checkpoint file"),
    ("train", ("--resume", "."), "the folder has no resume.pt"),
    ("play", ("--checkpoint", "nowhere/model_3.pt"), "no such checkpoint file"),
    ("play", ("--policy", "policies/No-Such-Task"), "tools/ship_policy.py RUN_DIR"),
    ("play", ("--step", "9", "--policy", "x"), "unrecognized arguments: --step"),
    ("play", ("--policy", "policies/Sit-And-Squat", "--motion", "Nope"),
     "--motion is for a policy of several motions; Sit-And-Squat follows one clip"),
    ("eval", ("--checkpoint", "nowhere/model_3.pt"), "no such checkpoint file"),
    ("eval", ("--episode", "2"), "unrecognized arguments: --episode"),
    ("deploy_check", ("--polic", "x"), "one of the arguments --policy --onnx is required"),
])
def test_argument_errors_are_one_line_before_the_simulator(module: str, args: tuple[str, ...],
                                                           message: str) -> None:
    proc = answer(module, *args)
    assert message in error_line(proc)
    assert loaded(proc) == "LOADED []"


def test_a_motion_the_policy_lacks_is_named_with_its_motions(tmp_path: Path) -> None:
    """The motions come from the run's task and recorded options (Chair-Motions' own list,
    Contact-Multi's --clips), before torch; the help lists them too."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "model_1.pt").write_bytes(b"not read before the motion is checked")
    (run / "run.json").write_text(json.dumps({"task": "Chair-Motions"}))
    proc = answer("play", "--checkpoint", str(run / "model_1.pt"), "--motion", "Lean-Backrest")
    assert error_line(proc) == (
        "error: unknown motion 'Lean-Backrest' (did you mean Lean-Backrest-I?); Chair-Motions "
        "plays Sit-And-Squat, Lean-Backrest-I, Step-Foot-Chair: pass one of them to --motion")
    assert loaded(proc) == "LOADED []"
    clips = ["data/humoto_clips/sit_and_squat.npz", "data/humoto_clips/lean_against_table.npz"]
    (run / "run.json").write_text(json.dumps({"task": "Contact-Multi",
                                              "task_options": {"clips": clips}}))
    proc = answer("play", "--checkpoint", str(run / "model_1.pt"), "--motion", "Nope")
    assert "Contact-Multi plays Sit-And-Squat, Lean-Against-Table:" in error_line(proc)
    assert loaded(proc) == "LOADED []"
    proc = answer("play", "--help")
    assert "Chair-Motions: Sit-And-Squat, Lean-Backrest-I, Step-Foot-Chair" in " ".join(
        proc.stdout.split())


def test_a_missing_policy_folder_says_how_one_is_made(tmp_path: Path) -> None:
    from contactmimic.errors import CheckpointError
    from contactmimic.rl.policy_loader import policy_file

    with pytest.raises(CheckpointError, match=r"no such folder; .*tools/ship_policy\.py RUN_DIR"):
        policy_file(None, str(tmp_path / "Sit-And-Squat"))
    with pytest.raises(CheckpointError, match=r"the folder has no policy\.pt"):
        policy_file(None, str(tmp_path))


def test_resume_of_a_run_folder_takes_its_resume_pt(tmp_path: Path) -> None:
    import argparse

    import torch

    from contactmimic.cli.train import _resumed_run

    (tmp_path / "run.json").write_text(json.dumps({"task": "Track-Stand-Squat",
                                                   "num_envs": 3, "max_iterations": 5}))
    torch.save({"actor_state_dict": {}, "iter": 2, "infos": {"task": "Track-Stand-Squat"}},
               tmp_path / "resume.pt")
    args = argparse.Namespace(resume=str(tmp_path), task=None, num_envs=None,
                              contacts_per_world=None, constraints_per_world=None,
                              max_iterations=None)
    run = _resumed_run(args)
    assert run is not None and run["task"] == "Track-Stand-Squat"
    assert args.resume == str(tmp_path / "resume.pt") and args.num_envs == 3


def test_the_world_count_is_the_env_configs_and_the_flag_overrides_it() -> None:
    """cm-train's worlds: ``EnvCfg.num_envs`` (the recipe's), at most ``CPU_NUM_ENVS`` on
    the CPU, ``--num-envs`` over both; the env config it builds the env from says so."""
    import argparse

    from contactmimic.cli.train import _configs, _Run
    from contactmimic.envs.env_cfg import CPU_NUM_ENVS, EnvCfg
    from contactmimic.registry import get_task

    assert EnvCfg().num_envs == 4096 and EnvCfg().worlds_on("cuda:0") == 4096
    assert EnvCfg().worlds_on("cpu") == CPU_NUM_ENVS == 8
    assert EnvCfg(num_envs=5).worlds_on("cpu") == 5
    spec = get_task("Track-Stand-Squat")
    assert spec.env_cfg().num_envs == 4096
    for flag, worlds in ((None, 8), (3, 3), (64, 64)):
        args = argparse.Namespace(seed=1, step_graph=None, contacts_per_world=None,
                                  constraints_per_world=None, threads=None, num_envs=flag,
                                  max_iterations=None, save_interval=None)
        env_cfg, _ = _configs(args, _Run(spec, {}, None, None))
        assert env_cfg.num_envs == worlds


def test_a_truncated_checkpoint_outside_a_run_folder_is_called_truncated(tmp_path: Path
                                                                          ) -> None:
    from contactmimic.errors import CheckpointError
    from contactmimic.rl.policy_loader import read_run

    (tmp_path / "model_5.pt").write_bytes(b"PK\x03\x04 cut short")
    with pytest.raises(CheckpointError, match="is not a readable checkpoint: it is truncated"):
        read_run(tmp_path / "model_5.pt")


def test_step_graph_help_names_the_default_the_code_has() -> None:
    from contactmimic.cli.train import build_parser
    from contactmimic.envs.env_cfg import EnvCfg

    helps = {a.option_strings[0]: a.help or "" for a in build_parser()._actions
             if a.option_strings}
    on, off = (("--step-graph", "--eager-step") if EnvCfg().capture_step_graph
               else ("--eager-step", "--step-graph"))
    assert "(the default" in helps[on]
    assert "the default" not in helps[off]


def test_help_descriptions_are_whole_sentences() -> None:
    import ast

    from contactmimic.cli.args import summary
    from contactmimic.utils.text import plural

    doc = ast.get_docstring(ast.parse((REPO / "tools" / "ship_policy.py").read_text()))
    assert summary(doc).endswith("load on a CPU with no training.")
    proc = answer("deploy_check", "--help")
    assert "report the paper's metrics beside cm-eval's (docs/deploy.md)." in " ".join(
        proc.stdout.split())
    assert (plural(1, "iteration"), plural(2, "episode")) == ("1 iteration", "2 episodes")
